#pragma once
// The study report (`wetdem study report DIR`): one self-contained HTML file with every figure
// inline as SVG (no external resource: it opens offline, from anywhere), and next to it each
// figure as a separate .svg and .png (the PNGs by `rsvg-convert`, Debian package librsvg2-bin,
// run as a subprocess; without it the PNGs are skipped and the report says so).
//
// Content, from the study directory's catalogue and run files (study/study_dir.hpp):
//   the findings table: one row per finding of the paper with wetdem's number, its interval and
//   a verdict (study/findings.hpp), also written as findings.csv next to the page
//   A/A0 against time, one plot per V, one curve per γ              (paper Figs. 4 and 9)
//   φ(y, z) maps of the smallest, a middle and the largest γ per V  (Figs. 3 and 8), the band
//   outlined and its bulk dashed
//   the regime per V: band width W(z) and surface z_surf(y) at the end of shear, one curve per
//   run, and a table of the band fit, heave, heap and verdict band / blocks per run
//   (study/regime.hpp)
//   y–z snapshots coloured by v_x, the driest and most cohesive run  (Figs. 2 and 5)
//   runs at equal Bo and V but different (γ, ρp) side by side        (Figs. 5–7)
//   φ against Bo_loc of the band's bulk cells per V with both fits   (Fig. 10)
//   the Bo_c / φ0 table (bootstrap intervals over runs, the runs behind each fit) against the
//   paper's, the same for every band cell (the paper's selection), the collapse verdicts
//   (collapse / no collapse / inconclusive, with numbers and reasons), the points' means over
//   their replicas, the run table, provenance.
// Whatever is missing (a run not done, a run file without fields or snapshots, a fit that is not
// possible) is shown as missing, with the reason; nothing is left out silently.
#include <string>
#include <vector>

namespace wetdem {

struct ReportOptions {
  std::string dir;    // the study directory (DIR/catalogue.sqlite)
  std::string out;    // the HTML file; default DIR/report/report.html
  std::string study;  // only this study of the directory; default: all of them
  // The SVG-to-PNG converter, looked up on PATH; empty: no PNGs.
  std::string png_converter = "rsvg-convert";
};

struct ReportOutcome {
  std::string html;               // the file written
  std::string findings_csv;       // the findings table as CSV, next to it (study/findings.hpp)
  std::vector<std::string> svgs;  // the figure files written
  std::vector<std::string> pngs;
  std::string png_note;              // why PNGs are missing ("" when every one was written)
  std::vector<std::string> missing;  // one line per piece of missing data
};

// Writes the report. Throws std::runtime_error when DIR has no catalogue, the study is unknown or
// a file cannot be written.
ReportOutcome write_study_report(const ReportOptions& options);

// Text made safe for HTML element content and attribute values.
std::string html_escape(const std::string& s);

}  // namespace wetdem
