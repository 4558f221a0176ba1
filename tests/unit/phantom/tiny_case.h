// Options for tiny phantom cases that generate in about a second (unit tests,
// also under the sanitizers): a coarse anatomy grid, small scans, no
// asymmetry warp.
#pragma once

#include "engine/phantom/phantom.h"

namespace fracrecon::phantom::testing_support {

inline PhantomOptions TinyOptions(uint64_t seed, int fragments = 5, int fractured_slices = 100) {
  PhantomOptions o;
  o.seed = seed;
  o.fragments = fragments;
  o.size = PhantomSize::kSmall;
  o.asymmetry_mm = 0.0;
  o.anatomy_spacing_mm = 1.0;
  o.min_fragment_mm3 = 600.0;
  o.fractured_scan = ScanOptions{.columns = 120,
                                 .rows = 120,
                                 .slices = fractured_slices,
                                 .pixel_mm = 1.0,
                                 .slice_mm = 1.3,
                                 .in_plane_offset_mm = 0.0};
  o.intact_scan = ScanOptions{.columns = 110,
                              .rows = 110,
                              .slices = 65,
                              .pixel_mm = 1.1,
                              .slice_mm = 1.6,
                              .oblique_deg = 4.0,
                              .in_plane_offset_mm = 0.0};
  return o;
}

}  // namespace fracrecon::phantom::testing_support
