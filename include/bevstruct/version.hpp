#pragma once
/// @file
/// The single source of bevstruct's version. CMakeLists.txt and setup.py parse
/// the three numbers below; nothing else may define a version.

#define BEVSTRUCT_VERSION_MAJOR 0
#define BEVSTRUCT_VERSION_MINOR 1
#define BEVSTRUCT_VERSION_PATCH 0

#define BEVSTRUCT_STR_DETAIL(x) #x
#define BEVSTRUCT_STR(x) BEVSTRUCT_STR_DETAIL(x)
/// "MAJOR.MINOR.PATCH"
#define BEVSTRUCT_VERSION_STRING                                              \
  BEVSTRUCT_STR(BEVSTRUCT_VERSION_MAJOR)                                      \
  "." BEVSTRUCT_STR(BEVSTRUCT_VERSION_MINOR) "." BEVSTRUCT_STR(BEVSTRUCT_VERSION_PATCH)

namespace bevstruct {
/// The library version as "MAJOR.MINOR.PATCH".
inline constexpr const char* version() { return BEVSTRUCT_VERSION_STRING; }
}  // namespace bevstruct
