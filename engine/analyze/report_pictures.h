// The report's pictures: the fragments before and after reduction, coloured
// per fragment, and the surface classes, from two orthographic viewpoints
// (anterior, medial, inferior), drawn with the software rasterizer (raster.h).
#pragma once

#include <string>
#include <vector>

#include "engine/analyze/raster.h"
#include "engine/analyze/report.h"
#include "engine/core/result.h"
#include "engine/core/surface_class.h"

namespace fracrecon::analyze {

// Surface-class colours: periosteal red, fracture green, articular blue.
Rgb ClassColour(SurfaceClass c);
inline constexpr Rgb kUnclassifiedColour = {170, 170, 170};
inline constexpr Rgb kOtherBoneColour = {205, 200, 185};  // fibula, talus: context only
// A distinct colour per tibial fragment (index in the result's order); the
// palette avoids the pure class colours.
Rgb FragmentColour(int index);
// The colour each result fragment is drawn with, in result order.
std::vector<Rgb> FragmentColours(const io::ReconstructionResult& result);

struct PictureRow {
  std::string caption;
  std::vector<RgbImage> images;  // one per view
};
struct Pictures {
  std::vector<std::string> views;  // e.g. "anterior", "medial"
  std::vector<PictureRow> rows;
  std::vector<std::string> notes;  // e.g. which fragments are not shown and why
};

// Renders the rows "before reduction", "after reduction", "surface classes
// (fractured)", "surface classes (reduced)" and, with a template, "template".
// One camera per view for all rows, fitted to the tibial fragments in both
// positions, so pictures in a column compare directly. Fibula and talus are
// drawn (in a neutral colour) only in the fragment rows of the anterior and
// side views. Then one row per candidate pose of an ambiguous fragment
// (ReportInput::candidate_poses): the pieces in place, pale, and the
// fragment at that pose in its colour; the frame includes those poses.
Result<Pictures> RenderPictures(const ReportInput& input);

}  // namespace fracrecon::analyze
