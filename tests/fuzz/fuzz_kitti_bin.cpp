// libFuzzer: arbitrary bytes as a KITTI velodyne .bin and as poses.txt. Each
// must read (a multiple of 16 bytes / 12 finite numbers a line) or throw
// bevstruct::IoError; the points read must be exactly the bytes given.
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "bevstruct/io/kitti.hpp"

// The readers take a path, so each input goes through a file: in /dev/shm
// (RAM) where there is one, since a disk-backed /tmp made this target ~10x slower.
static std::string tmp_path(const char* what) {
  const char* dir = ::access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
  return std::string(dir) + "/bevstruct_fuzz_" + std::to_string(::getpid()) + "_" + what;
}

static void write_file(const std::string& p, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(p.c_str(), "wb");
  if (!f) __builtin_trap();
  if (size) std::fwrite(data, 1, size, f);
  std::fclose(f);
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string bin = tmp_path("velodyne.bin"), poses = tmp_path("poses.txt");
  write_file(bin, data, size);
  try {
    const auto pts = bevstruct::read_velodyne_bin(bin);
    if (size % 16 != 0 || pts.size() * 16 != size) __builtin_trap();  // must have refused
    if (size && std::memcmp(pts.data(), data, size) != 0) __builtin_trap();
  } catch (const bevstruct::IoError&) {
    if (size % 16 == 0) __builtin_trap();  // a whole number of points must read
  }
  write_file(poses, data, size);
  try {
    const auto T = bevstruct::read_kitti_poses(poses);
    for (const auto& M : T)
      if (!M.allFinite()) __builtin_trap();
  } catch (const bevstruct::IoError&) {
  }
  return 0;
}
