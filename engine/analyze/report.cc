#include "engine/analyze/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <system_error>

#include "engine/analyze/png.h"
#include "engine/analyze/report_pictures.h"

namespace fracrecon::analyze {
namespace {

std::string Escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string Num(double v, int precision) {
  if (!std::isfinite(v)) return "&ndash;";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", precision, v);
  return buffer;
}

std::string Num(const std::optional<double>& v, int precision) {
  return v ? Num(*v, precision) : std::string("&ndash;");
}

std::string Int(const std::optional<int64_t>& v) { return v ? std::to_string(*v) : std::string("&ndash;"); }

std::string Hex(const Rgb& c) {
  char buffer[8];
  std::snprintf(buffer, sizeof buffer, "#%02x%02x%02x", c[0], c[1], c[2]);
  return buffer;
}

std::string Swatch(const Rgb& c) { return "<span class=\"sw\" style=\"background:" + Hex(c) + "\"></span>"; }

std::string Row(std::string_view key, const std::string& value) {
  return "<tr><th>" + std::string(key) + "</th><td>" + value + "</td></tr>\n";
}

const char* kStyle = R"(
body{font-family:system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:1.5em auto;max-width:1400px;color:#222;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
.sub{color:#666;margin-top:0}
table{border-collapse:collapse;font-size:.9em}th,td{border:1px solid #ddd;padding:.25em .5em;text-align:right}
th{background:#f4f4f4}td.l,th.l{text-align:left}table.kv th{text-align:left}
tr.unplaced td{background:#fff4e5}tr.other td{color:#777}
.sw{display:inline-block;width:.9em;height:.9em;border:1px solid #888;vertical-align:middle;margin-right:.3em}
.warn{background:#fff4e5;border-left:4px solid #e69500;padding:.4em 1em}
.grid{display:grid;grid-template-columns:max-content repeat(3,max-content);gap:.4em 1em;align-items:center}
.grid img{border:1px solid #ddd}.cap{max-width:14em;font-size:.9em}
.hists{display:flex;flex-wrap:wrap;gap:1em}.hists figure{margin:0}figcaption{font-size:.85em;color:#444}
.legend span{margin-right:1.2em}.note{font-size:.85em;color:#555}
)";

std::string StatusText(io::FragmentStatus s) { return std::string(io::ToString(s)); }

// An inline SVG bar chart of one histogram.
std::string HistogramSvg(const io::AlignmentErrorHistogram& h, const Rgb& colour) {
  const std::vector<double>& edges = *h.bin_edges_mm;
  const std::vector<int64_t>& counts = *h.counts;
  const int bins = static_cast<int>(counts.size());
  const int bar = 20, left = 40, top = 10, plot_h = 110, width = left + bins * bar + 10,
            height = top + plot_h + 38;
  const int64_t max_count = std::max<int64_t>(1, *std::max_element(counts.begin(), counts.end()));
  std::string svg = "<svg width=\"" + std::to_string(width) + "\" height=\"" + std::to_string(height) +
                    "\" viewBox=\"0 0 " + std::to_string(width) + " " + std::to_string(height) +
                    "\" role=\"img\" font-size=\"9\" font-family=\"sans-serif\">";
  svg += "<line x1=\"" + std::to_string(left) + "\" y1=\"" + std::to_string(top + plot_h) + "\" x2=\"" +
         std::to_string(width - 5) + "\" y2=\"" + std::to_string(top + plot_h) + "\" stroke=\"#444\"/>";
  svg += "<text x=\"" + std::to_string(left - 4) + "\" y=\"" + std::to_string(top + 8) +
         "\" text-anchor=\"end\">" + std::to_string(max_count) + "</text>";
  svg += "<text x=\"" + std::to_string(left - 4) + "\" y=\"" + std::to_string(top + plot_h) +
         "\" text-anchor=\"end\">0</text>";
  for (int b = 0; b < bins; ++b) {
    const int64_t c = counts[static_cast<size_t>(b)];
    const double hgt = static_cast<double>(c) / static_cast<double>(max_count) * plot_h;
    const int x = left + b * bar;
    const bool overflow = b == bins - 1;
    svg += "<rect x=\"" + std::to_string(x + 1) + "\" y=\"" + Num(top + plot_h - hgt, 1) + "\" width=\"" +
           std::to_string(bar - 2) + "\" height=\"" + Num(hgt, 1) + "\" fill=\"" +
           (overflow ? std::string("#999") : Hex(colour)) +
           "\" stroke=\"#555\" stroke-width=\"0.5\"><title>" + Num(edges[static_cast<size_t>(b)], 2) +
           "&ndash;" + Num(edges[static_cast<size_t>(b) + 1], 2) + " mm: " + std::to_string(c) +
           "</title></rect>";
    if (b % 2 == 0 || overflow) {
      const std::string label =
          overflow ? "&gt;" + Num(edges[static_cast<size_t>(b)], 1) : Num(edges[static_cast<size_t>(b)], 1);
      svg += "<text x=\"" + std::to_string(x + (overflow ? bar / 2 : 0)) + "\" y=\"" +
             std::to_string(top + plot_h + 12) + "\" text-anchor=\"middle\">" + label + "</text>";
    }
  }
  svg += "<text x=\"" + std::to_string(left + bins * bar / 2) + "\" y=\"" + std::to_string(height - 6) +
         "\" text-anchor=\"middle\">|point-to-plane distance| to the template (mm)</text></svg>";
  return svg;
}

std::string SeriesText(const std::optional<io::SeriesInfo>& s) {
  if (!s) return "&ndash;";
  std::string out;
  if (s->dimensions) {
    out += std::to_string((*s->dimensions)[0]) + " &times; " + std::to_string((*s->dimensions)[1]) +
           " &times; " + std::to_string((*s->dimensions)[2]) + " voxels";
  }
  if (s->spacing_mm) {
    out += (out.empty() ? "" : ", ") + Num(s->spacing_mm->x(), 3) + " &times; " + Num(s->spacing_mm->y(), 3) +
           " &times; " + Num(s->spacing_mm->z(), 3) + " mm";
  }
  if (s->slices) out += (out.empty() ? "" : ", ") + std::to_string(*s->slices) + " slices";
  if (s->series_instance_uid)
    out += (out.empty() ? "" : ", ") + std::string("UID ") + Escape(*s->series_instance_uid);
  return out.empty() ? "&ndash;" : out;
}

}  // namespace

ReportInput MakeReportInput(const AnalyzeInput& input, const io::ReconstructionResult& result,
                            std::string title) {
  ReportInput r;
  r.result = &result;
  r.title = std::move(title);
  for (const AnalyzeFragment& f : input.fragments) {
    if (f.mesh != nullptr) r.meshes.push_back({f.id, f.mesh, f.face_class});
    const std::string why = UnplacedReason(f);
    if (!why.empty()) r.why_unplaced[f.id] = why;
    if (f.solve == nullptr && f.bone == io::FragmentBone::kTibia) {
      r.warnings.push_back(f.id + " was not given to the solver: reported unplaced with the identity");
    } else if (f.solve == nullptr) {
      r.warnings.push_back(
          f.id + " (" + std::string(io::ToString(f.bone)) +
          ") is outside the tibial puzzle: reported unplaced with the identity, shown for context");
    } else if (f.solve->status == solve::FragmentStatus::kUnplaced) {
      std::string warning = f.id + " could not be placed: " + why;
      // The poses it was torn between are kept (decision 0076): a person who
      // can tell which is right gives it as the fragment's initial pose.
      if (const size_t n = f.solve->candidate_transforms.size(); n > 0) {
        r.candidate_poses[f.id] = f.solve->candidate_transforms;
        warning += ". Its " + std::to_string(n) +
                   " candidate poses are kept in solve.json (candidate_transforms, numbered 1.." +
                   std::to_string(n) + ") and drawn below; one can be given as its initial pose";
      }
      r.warnings.push_back(std::move(warning));
    }
    if (f.face_class.empty() && f.bone == io::FragmentBone::kTibia) {
      r.warnings.push_back(f.id +
                           " has no surface classes: its areas by class and outer-to-total % are unknown (0 "
                           "and absent in result.json)");
    }
  }
  if (input.solve != nullptr) {
    const solve::TemplateSolveResult& t = input.solve->template_result;
    if (t.mesh.TriangleCount() > 0) r.template_mesh = &t.mesh;
    r.template_residual_mm = t.residual_mean_mm;
    r.template_passed = t.passed_staged_test;
    if (!t.passed_staged_test) {
      r.warnings.push_back("the template registration did not pass its staged test (residual " +
                           Num(t.residual_mean_mm, 2) +
                           " mm on the base fragment): every placement rests on it");
    }
    // An ambiguous template pose: by default the solver then leaves every
    // fragment unplaced (SolveOptions::refuse_on_ambiguous_template), and the
    // page says why once, here, and what to check; when a caller keeps the
    // placements, every pose rests on an uncertain frame. On bench/solve_cases
    // it fired exactly on the 3 of 26 cases whose template was 59-178 degrees
    // off, two of them a base merged with a displaced piece (decision 0057).
    if (!t.ambiguity_note.empty()) {
      r.warnings.push_back("the template pose on the base fragment is ambiguous (" + t.ambiguity_note +
                           "): no fragment placed on it can be trusted; the base may hold a displaced "
                           "fragment the segmentation did not split, so check the base in the pictures");
    }
    const bool any_placed =
        std::any_of(input.solve->fragments.begin(), input.solve->fragments.end(),
                    [](const auto& f) { return f.status == solve::FragmentStatus::kPlaced; });
    if (any_placed && !input.solve->global.ran) {
      r.warnings.push_back("global alignment did not run (" +
                           (input.solve->global.stop_reason.empty() ? std::string("no reason given")
                                                                    : input.solve->global.stop_reason) +
                           "): transforms are the one-by-one placements");
    }
  }
  return r;
}

Result<std::string> FormatReportHtml(const ReportInput& input) {
  if (input.result == nullptr) return MakeError(ErrorCode::kInvalidArgument, "report: no result");
  const io::ReconstructionResult& res = *input.result;
  std::map<std::string, const ReportMesh*> mesh_of;
  for (const ReportMesh& m : input.meshes) {
    if (res.Find(m.id) == nullptr) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "report: surface for \"" + m.id + "\", which is not in the result");
    }
    if (m.mesh != nullptr && !m.face_class.empty() &&
        static_cast<int>(m.face_class.size()) != m.mesh->TriangleCount()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "report: " + m.id + ": " + std::to_string(m.face_class.size()) + " face classes for " +
                           std::to_string(m.mesh->TriangleCount()) + " triangles");
    }
    mesh_of[m.id] = &m;
  }
  const std::vector<Rgb> colours = FragmentColours(res);
  int placed = 0, unplaced = 0, others = 0;
  for (const io::ResultFragment& f : res.fragments) {
    if (f.BoneOrTibia() != io::FragmentBone::kTibia) {
      ++others;
    } else if (f.status == io::FragmentStatus::kUnplaced) {
      ++unplaced;
    } else if (f.status == io::FragmentStatus::kPlaced) {
      ++placed;
    }
  }

  std::string h;
  h.reserve(1 << 20);
  h += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" +
       Escape(input.title) + "</title>\n<style>" + kStyle + "</style>\n</head>\n<body>\n";
  h += "<h1>" + Escape(input.title) + "</h1>\n<p class=\"sub\">Result " + Escape(res.schema) +
       (res.engine_version ? ", engine " + Escape(*res.engine_version) : std::string()) +
       ". All geometry in the fractured CT's patient frame (LPS), millimetres.</p>\n";

  // Case summary.
  h += "<h2>Case summary</h2>\n<table class=\"kv\" id=\"summary\">\n";
  h += Row("Tibial fragments", std::to_string(res.severity.fragment_count) + " (base " +
                                   Escape(res.base_fragment) + ", " + std::to_string(placed) + " placed, " +
                                   std::to_string(unplaced) + " unplaced)");
  if (others > 0) h += Row("Other bones (not in the puzzle)", std::to_string(others));
  h += Row("Total fracture area", Num(res.severity.total_fracture_area_mm2, 1) + " mm&sup2;");
  h += Row("Fragments with articular surface", Int(res.severity.articular_fragment_count));
  h += Row("Largest displacement (placed)", Num(res.severity.max_displacement_mm, 2) + " mm");
  h +=
      Row("Largest angular dislocation (placed)", Num(res.severity.max_angular_dislocation_deg, 1) + "&deg;");
  h += Row("Global alignment error",
           Num(res.global_alignment_error_mm, 3) +
               " mm (mean |point-to-plane| of base and placed outer surfaces to the template)");
  if (input.template_residual_mm) {
    std::string t = Num(*input.template_residual_mm, 3) + " mm on the base fragment's outer surface";
    if (input.template_passed)
      t += *input.template_passed ? " (passed the staged test)" : " (FAILED the staged test)";
    h += Row("Template registration residual", t);
  }
  if (const auto it = res.timings_s.find("total"); it != res.timings_s.end()) {
    h += Row("Total time", Num(it->second, 1) + " s");
  }
  h += "</table>\n";

  if (!input.warnings.empty()) {
    h += "<h2>Warnings</h2>\n<div class=\"warn\"><ul id=\"warnings\">\n";
    for (const std::string& w : input.warnings) h += "<li>" + Escape(w) + "</li>\n";
    h += "</ul></div>\n";
  }

  // Per-fragment table.
  h += "<h2>Fragments</h2>\n<table id=\"fragments\">\n<tr><th class=\"l\">Fragment</th><th "
       "class=\"l\">Bone</th>"
       "<th class=\"l\">Status</th><th>Label</th><th>Volume<br>mm&sup3;</th><th>Periosteal<br>mm&sup2;</th>"
       "<th>Fracture<br>mm&sup2;</th><th>Articular<br>mm&sup2;</th><th>Total<br>mm&sup2;</th><th>Outer<br>%</"
       "th>"
       "<th>Displacement<br>mm</th><th>Angular disl.<br>&deg;</th><th>Rotation<br>&deg;</th>"
       "<th>Alignment error<br>mm</th><th>Points<br>sampled / matched / unmatched</th>"
       "<th class=\"l\">Why unplaced</th></tr>\n";
  for (size_t i = 0; i < res.fragments.size(); ++i) {
    const io::ResultFragment& f = res.fragments[i];
    const bool tibial = f.BoneOrTibia() == io::FragmentBone::kTibia;
    const bool moved = f.status != io::FragmentStatus::kUnplaced;
    std::string cls = !tibial ? " class=\"other\"" : (moved ? "" : " class=\"unplaced\"");
    h += "<tr id=\"fragment-" + Escape(f.id) + "\"" + cls + "><td class=\"l\">" + Swatch(colours[i]) +
         Escape(f.id) + "</td><td class=\"l\">" + std::string(io::ToString(f.BoneOrTibia())) +
         "</td><td class=\"l\">" + StatusText(f.status) + "</td><td>" + std::to_string(f.label) +
         "</td><td>" + Num(f.volume_mm3, 0) + "</td>";
    // Unclassified (e.g. fibula, talus): class areas unknown rather than 0.
    const bool classified =
        f.outer_to_total_pct || f.area_mm2.periosteal + f.area_mm2.fracture + f.area_mm2.articular > 0;
    for (const double a : {f.area_mm2.periosteal, f.area_mm2.fracture, f.area_mm2.articular}) {
      h += "<td>" + (classified ? Num(a, 1) : std::string("&ndash;")) + "</td>";
    }
    h += "<td>" + Num(f.area_mm2.total, 1) + "</td><td>" + Num(f.outer_to_total_pct, 1) + "</td>";
    if (moved && tibial) {  // the base: 0 by definition
      h += "<td>" + Num(f.displacement_mm, 2) + "</td><td>" + Num(f.angular_dislocation_deg, 1) +
           "</td><td>" + Num(f.rotation_angle_deg, 1) + "</td>";
    } else {
      h += "<td>&ndash;</td><td>&ndash;</td><td>&ndash;</td>";
    }
    h += "<td>" + (moved && tibial ? Num(f.alignment_error_mm, 3) : std::string("&ndash;")) + "</td>";
    h +=
        "<td>" +
        (f.points ? Int(f.points->sampled) + " / " + Int(f.points->matched) + " / " + Int(f.points->unmatched)
                  : std::string("&ndash;")) +
        "</td>";
    const auto why = input.why_unplaced.find(f.id);
    h += "<td class=\"l\">" + (why != input.why_unplaced.end() ? Escape(why->second) : std::string()) +
         "</td></tr>\n";
  }
  h += "</table>\n<p class=\"note\">Displacement: how far the fracture moved the fragment's volume centroid "
       "(centroid minus its reduced position). Angular dislocation: angle between the fragment's longest "
       "principal "
       "axis before and after reduction, as lines (0&ndash;90&deg;). Rotation: the rotation angle of the "
       "reduction "
       "itself. Outer %: (periosteal + articular) / total area. Alignment error: mean |point-to-plane| "
       "distance of the "
       "outer-surface vertices to the template after reduction. The base fragment defines the frame and does "
       "not "
       "move.</p>\n";

  // Pictures.
  FRACRECON_ASSIGN_OR_RETURN(const Pictures pictures, RenderPictures(input));
  h += "<h2>Pictures</h2>\n<p class=\"legend\">";
  for (size_t i = 0; i < res.fragments.size(); ++i) {
    const io::ResultFragment& f = res.fragments[i];
    if (!mesh_of.contains(f.id)) continue;
    h += "<span>" + Swatch(colours[i]) + Escape(f.id) +
         (f.BoneOrTibia() == io::FragmentBone::kTibia
              ? std::string()
              : " (" + std::string(io::ToString(f.BoneOrTibia())) + ")") +
         "</span>";
  }
  h += "</p>\n<p class=\"legend\">Surface classes: <span>" + Swatch(ClassColour(SurfaceClass::kPeriosteal)) +
       "periosteal</span><span>" + Swatch(ClassColour(SurfaceClass::kFracture)) + "fracture</span><span>" +
       Swatch(ClassColour(SurfaceClass::kArticular)) + "articular</span><span>" +
       Swatch(kUnclassifiedColour) + "unclassified</span><span>" + Swatch(kOtherBoneColour) +
       "fibula / talus</span></p>\n";
  for (const std::string& n : pictures.notes) h += "<p class=\"note\">" + Escape(n) + "</p>\n";
  h += "<div class=\"grid\" id=\"pictures\">\n<div></div>";
  for (const std::string& v : pictures.views) h += "<div><b>" + Escape(v) + " view</b></div>";
  h += "\n";
  for (const PictureRow& row : pictures.rows) {
    h += "<div class=\"cap\">" + Escape(row.caption) + "</div>";
    for (size_t v = 0; v < row.images.size(); ++v) {
      FRACRECON_ASSIGN_OR_RETURN(const std::string uri, PngDataUri(row.images[v]));
      h += "<img width=\"" + std::to_string(row.images[v].width) + "\" height=\"" +
           std::to_string(row.images[v].height) + "\" alt=\"" + Escape(row.caption) + ", " +
           Escape(pictures.views[v]) + " view\" src=\"" + uri + "\">";
    }
    h += "\n";
  }
  h +=
      "</div>\n<p class=\"note\">Orthographic views in the patient frame. Anterior and side views: superior "
      "up, the anterior view with the patient's right on the left. Inferior view: looking up at the plafond, "
      "anterior up. Unplaced fragments appear only before reduction.</p>\n";

  // Histograms.
  h += "<h2>Alignment error histograms</h2>\n<div class=\"hists\" id=\"histograms\">\n";
  int hist_count = 0;
  for (size_t i = 0; i < res.fragments.size(); ++i) {
    const io::ResultFragment& f = res.fragments[i];
    if (!f.alignment_error_histogram || !f.alignment_error_histogram->bin_edges_mm ||
        !f.alignment_error_histogram->counts || f.alignment_error_histogram->counts->empty()) {
      continue;
    }
    ++hist_count;
    h += "<figure id=\"histogram-" + Escape(f.id) + "\">" +
         HistogramSvg(*f.alignment_error_histogram, colours[i]) + "<figcaption>" + Escape(f.id) + " (" +
         StatusText(f.status) + "): mean " + Num(f.alignment_error_mm, 3) + " mm over " +
         std::to_string(std::accumulate(f.alignment_error_histogram->counts->begin(),
                                        f.alignment_error_histogram->counts->end(), int64_t{0})) +
         " outer vertices; grey bar: beyond " +
         Num((*f.alignment_error_histogram
                   ->bin_edges_mm)[f.alignment_error_histogram->bin_edges_mm->size() - 2],
             2) +
         " mm</figcaption></figure>\n";
  }
  if (hist_count == 0) h += "<p>No fragment has an alignment-error histogram.</p>\n";
  h += "</div>\n";

  // Timings and inputs.
  h += "<h2>Timings</h2>\n<table class=\"kv\" id=\"timings\">\n";
  for (const auto& [stage, seconds] : res.timings_s) {
    if (stage != "total") h += Row(Escape(stage), Num(seconds, 2) + " s");
  }
  if (const auto it = res.timings_s.find("total"); it != res.timings_s.end()) {
    h += Row("total", Num(it->second, 2) + " s");
  }
  h += "</table>\n";
  if (res.inputs) {
    h += "<h2>Inputs</h2>\n<table class=\"kv\">\n";
    h += Row("Fractured series", SeriesText(res.inputs->fractured));
    h += Row("Intact series", SeriesText(res.inputs->intact));
    h += "</table>\n";
  }
  h += "</body>\n</html>\n";
  return h;
}

Status WriteReport(const ReportInput& input, const std::filesystem::path& html_path) {
  FRACRECON_ASSIGN_OR_RETURN(const std::string html, FormatReportHtml(input));
  std::filesystem::path tmp = html_path;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return MakeError(ErrorCode::kIo, html_path.string() + ": cannot open for writing");
    out.write(html.data(), static_cast<std::streamsize>(html.size()));
    out.close();
    if (!out) return MakeError(ErrorCode::kIo, html_path.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, html_path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    return MakeError(ErrorCode::kIo, html_path.string() + ": cannot rename into place");
  }
  return {};
}

}  // namespace fracrecon::analyze
