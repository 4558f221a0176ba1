// The three kinds of bone surface the paper distinguishes on a fragment:
// periosteal (outer cortex), fracture (exposed by the break) and articular
// (the joint face). Shared by classification, solving, analysis and the
// PLY/report colouring; the numeric values are the ones written to PLY
// face attributes and truth files (0, 1, 2).
#pragma once

#include <cstdint>
#include <string_view>

namespace fracrecon {

enum class SurfaceClass : uint8_t { kPeriosteal = 0, kFracture = 1, kArticular = 2 };
inline constexpr int kSurfaceClassCount = 3;

inline std::string_view SurfaceClassName(SurfaceClass c) {
  switch (c) {
    case SurfaceClass::kPeriosteal: return "periosteal";
    case SurfaceClass::kFracture: return "fracture";
    case SurfaceClass::kArticular: return "articular";
  }
  return "unknown";
}

// The outer surface S^{k,o} the solver matches to the template: everything
// the break did not create (periosteal and articular).
inline bool IsOuterSurface(SurfaceClass c) { return c != SurfaceClass::kFracture; }

}  // namespace fracrecon
