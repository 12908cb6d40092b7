// libFuzzer: arbitrary bytes as Ouster metadata JSON. Must either parse into a
// valid SensorModel or throw bevstruct::IoError / bevstruct::Error.
#include <cstddef>
#include <cstdint>
#include <string>

#include "bevstruct/cloud/sensor_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const auto m = bevstruct::SensorModel::from_ouster_json_string(std::string(reinterpret_cast<const char*>(data), size));
    m.validate();
    if (m.rows() <= 64 && m.columns <= 4096) {
      bevstruct::BeamLut<float> lut(m);
      (void)lut;
    }
  } catch (const bevstruct::IoError&) {
  } catch (const bevstruct::Error&) {
  }
  return 0;
}
