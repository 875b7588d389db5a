// The study report (reports/report.hpp) on small hand-made study directories: a catalogue and run
// files written directly, so that the cases the CI study does not have are covered: runs at equal
// Bo with different (γ, ρp) (the comparison figures and a collapse verdict), a dry-only study
// (the Bo_c fits are impossible and the table says why), and the catalogue's study record.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "db/catalogue.hpp"
#include "db/run_file.hpp"
#include "reports/report.hpp"
#include "run/run_record.hpp"
#include "study/results.hpp"

namespace fs = std::filesystem;

namespace wetdem {
namespace {

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct FakeRun {
  std::string id;
  double bond, gamma, rho_p, v_shear;
  double slope;               // A/A0 = 1 + slope t
  std::vector<double> pairs;  // (bo_local, phi) of the band cells
  bool settled = true;        // deposition at rest before max_duration
  std::string canonical =
      {};  // its canonical scene ("": its id); replicas share one up to the seed lines
};

// A study directory with these runs, all done, each with a series and a 3 x 2 field window.
class StudyDir {
 public:
  explicit StudyDir(const std::vector<FakeRun>& runs) {
    static int counter = 0;
    dir_ =
        fs::temp_directory_path() / fmt::format("wetdem_test_report_{}_{}", ::getpid(), counter++);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    Catalogue cat = Catalogue::open((dir_ / "catalogue.sqlite").string());
    cat.upsert_study("fake", "/studies/fake.toml", "[study]\nname = \"fake\" # <b>&\n",
                     "Bo = 9 gamma / ...");
    std::int64_t point = 0;
    for (const FakeRun& f : runs) {
      CatalogueRun r;
      r.id = f.id;
      r.scene_text = "[cell]\ndiameter_min = 0.83e-3\ndiameter_max = 1.24e-3\n";
      r.canonical = f.canonical.empty() ? f.id : f.canonical;
      r.bond = f.bond, r.gamma = f.gamma, r.rho_p = f.rho_p, r.v_shear = f.v_shear;
      cat.add_run("fake", point++, r);
      const std::int64_t a = cat.begin_attempt(f.id, "testhost", 1, 1, -1, "0.1.0", "abc");
      cat.end_attempt(f.id, a, "done", "", 12.5);
      fs::create_directories(dir_ / "runs" / f.id);
      RunFile rf = RunFile::create((dir_ / "runs" / f.id / "run.h5").string());
      std::vector<double> series;
      for (int k = 0; k <= 20; ++k) {
        const double t = 0.05 * k;
        series.insert(series.end(), {t, 1 + f.slope * t, 1, 0, 4, 0, 0, 0});
      }
      rf.write_table("/series", series, 8,
                     {"t", "A_over_A0", "A", "kinetic_energy", "coordination", "bridges",
                      "wall_force_a", "wall_force_b"});
      // 2 rows of z, 3 columns of y.
      rf.write_table("/fields/0/phi", {0.6, 0.55 - f.slope, 0.6, 0.3, 0.25, 0.0}, 3, {});
      rf.write_table("/fields/0/band", {0, 1, 0, 0, 1, 0}, 3, {});
      rf.write_table("/fields/0/bo_local", {f.bond, f.bond, f.bond, f.bond, f.bond, f.bond}, 3, {});
      rf.write_table("/fields/0/y", {0.5e-3, 1.5e-3, 2.5e-3}, 1, {"y"});
      rf.write_table("/fields/0/z", {0.5e-3, 1.5e-3}, 1, {"z"});
      // The band's bulk as wetdem run writes it (run/observers.cpp): the mask, the window's
      // surface per column, and band_pairs holding the bulk band cells' (Bo_loc, φ).
      rf.write_table("/fields/0/bulk", {0, 1, 0, 0, 0, 0}, 3, {});
      rf.write_table("/fields/0/z_surf", {4e-3, 4e-3, 4e-3}, 1, {"z_surf"});
      rf.write_table("/fields/0/band_pairs", f.pairs, 2, {"bo_local", "phi"});
      rf.set_attribute("/fields/0", "band_pairs_cells", kBandPairsGeometric);
      rf.set_attribute("/fields/0", "bulk_d_mean", 1.035e-3);
      rf.set_attribute("/fields/0", "bulk_floor_top", 1.24e-3);
      rf.set_attribute("/fields/0", "bulk_wall_lo", 1.24e-3);
      rf.set_attribute("/fields/0", "bulk_wall_hi", 3e-3 - 1.24e-3);
      rf.set_attribute("/fields/0", "bulk_above_floor_dp", 1.0);
      rf.set_attribute("/fields/0", "bulk_below_surface_dp", 2.0);
      rf.set_attribute("/fields/0", "bulk_from_wall_dp", 1.0);
      rf.set_attribute("/fields/0", "t0", 0.5);
      rf.set_attribute("/fields/0", "t1", 1.0);
      rf.set_attribute("/deposition", "settled", static_cast<std::int64_t>(f.settled));
      rf.commit();
    }
  }
  ~StudyDir() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string html() const { return read(dir_ / "report" / "report.html"); }
  ReportOutcome report() const {
    ReportOptions o;
    o.dir = dir_.string();
    o.png_converter = "";  // no PNGs: the unit tests do not depend on librsvg
    return write_study_report(o);
  }
  const fs::path& dir() const { return dir_; }

 private:
  fs::path dir_;
};

TEST(Report, EqualBondRunsAreComparedAndGetAVerdict) {
  // Bo 8.564 at 2000 kg/m³ (γ = 0.08) and at 850 kg/m³ (γ = 0.034), and a dry run.
  const StudyDir d(
      {{"dry0000000000000", 0, 0, 2000, 0.016, 0.0, {0, 0.60, 0, 0.61, 0, 0.59}},
       {"wet2000000000000", 8.564, 0.08, 2000, 0.016, 0.02, {8, 0.55, 9, 0.54, 10, 0.53}},
       {"wet0850000000000", 8.564, 0.034, 850, 0.016, 0.021, {8, 0.56, 9, 0.54, 11, 0.52}}});
  const ReportOutcome out = d.report();
  const std::string h = d.html();
  EXPECT_NE(h.find("<h3>Bo ≈ 8.564, V = 0.016 m/s</h3>"), std::string::npos)
      << "the equal-Bo group";
  EXPECT_TRUE(fs::exists(d.dir() / "report" / "equal_bo_V0.016_Bo8.564_area.svg"));
  // Both wet runs' φ maps and their A/A0 curves, told apart by ρp in the legend.
  EXPECT_NE(h.find("ρp = 850"), std::string::npos);
  EXPECT_TRUE(fs::exists(d.dir() / "report" / "phi_wet0850000000000.svg"));
  // The collapse check's verdict table, with its explanation line.
  EXPECT_NE(h.find("<th>verdict</th>"), std::string::npos);
  EXPECT_EQ(h.find("No verdict"), std::string::npos);
  // Both fits are possible (9 pairs, falling φ): numbers in the table, the paper's 80.58 beside.
  EXPECT_EQ(h.find("no fit:"), std::string::npos);
  EXPECT_NE(h.find("<td>80.58</td>"), std::string::npos);
  // No v_x in these field windows: the regime plots are drawn (empty, with the reason under
  // them) and the regime table says why each run is not measured.
  EXPECT_TRUE(fs::exists(d.dir() / "report" / "regime_width_V0.016.svg"));
  EXPECT_TRUE(fs::exists(d.dir() / "report" / "regime_surface_V0.016.svg"));
  EXPECT_NE(h.find("not measured: run wet0850000000000: no field window with v_x"), std::string::npos);
  // No snapshots in these runs: shown as missing, with the reason.
  EXPECT_NE(h.find("has no /snapshots (no [output.snapshots])"), std::string::npos);
  EXPECT_FALSE(out.missing.empty());
  // No converter: the page says the PNGs were skipped.
  EXPECT_TRUE(out.pngs.empty());
  EXPECT_NE(h.find("PNGs skipped"), std::string::npos);
  // The study file's text, escaped; the run host.
  EXPECT_NE(h.find("name = &quot;fake&quot; # &lt;b&gt;&amp;"), std::string::npos);
  EXPECT_NE(h.find("testhost"), std::string::npos);
}

TEST(Report, PointMeansOverReplicasAndThreeAnswerVerdicts) {
  // Three replicas of the dry point (the same canonical scene up to its seed lines) and single
  // runs of the two wet materials at Bo 8.564.
  std::vector<FakeRun> runs;
  for (int k = 0; k < 3; ++k) {
    FakeRun f{fmt::format("dry{:013d}", k), 0, 0, 2000, 0.016, 0.001 * k,
              {0, 0.60, 0, 0.61, 0, 0.59}};
    f.canonical = fmt::format("x = 1\nsimulation.seed = {0}\ncell.seed = {0}\n", k);
    runs.push_back(f);
  }
  runs.push_back(
      {"wet2000000000000", 8.564, 0.08, 2000, 0.016, 0.02, {8, 0.55, 9, 0.54, 10, 0.53}});
  runs.push_back(
      {"wet0850000000000", 8.564, 0.034, 850, 0.016, 0.021, {8, 0.56, 9, 0.54, 11, 0.52}});
  const StudyDir d(runs);
  d.report();
  const std::string h = d.html();
  const std::size_t points = h.find("<h2 id=\"points\">");
  ASSERT_NE(points, std::string::npos);
  const std::string table = h.substr(points, h.find("</table>", points) - points);
  EXPECT_NE(table.find("<td>3 of 3</td>"), std::string::npos) << "the dry point has 3 replicas";
  EXPECT_NE(table.find("(n 3)"), std::string::npos) << "with a t interval over them";
  EXPECT_NE(table.find("(1 run: no interval)"), std::string::npos) << "a single run says so";
  // The verdict: inconclusive (6 series samples in the last quarter cannot show a plateau), with
  // its reason.
  EXPECT_NE(h.find("<td class=\"missing\">inconclusive</td>"), std::string::npos);
  EXPECT_NE(h.find("not stationary: run wet"), std::string::npos);
  // The Bo_c table names the runs and points behind each fit, and says why there is no interval:
  // with 3 of the 5 runs dry (Bo_loc = 0 only), (3/5)^5 = 7.8 % of the resamples hold no spread in
  // Bo_loc, more than the 2.5 % a 95 % percentile interval can lose.
  EXPECT_NE(h.find("<td>5 (3 points)</td>"), std::string::npos);
  EXPECT_NE(h.find("(no interval: "), std::string::npos);
  EXPECT_NE(h.find("resamples had no slope to fit"), std::string::npos);
}

TEST(Report, AnUnsettledDepositionIsMarkedInTheRunTable) {
  // A run whose deposition stopped at max_duration (deposition_settled = 0) carries a visible
  // mark in its row of the run table; a settled one does not.
  FakeRun calm{"calm000000000000", 0, 0, 2000, 0.016, 0.0, {0, 0.60, 0, 0.61, 0, 0.59}};
  FakeRun busy{"busy000000000000", 0, 0, 850, 0.016, 0.0, {0, 0.60, 0, 0.61, 0, 0.59}};
  busy.settled = false;
  const StudyDir d({calm, busy});
  d.report();
  const std::string h = d.html();
  const std::string mark = "deposition not settled";
  const std::size_t at = h.find(mark);
  ASSERT_NE(at, std::string::npos);
  EXPECT_EQ(h.find(mark, at + 1), std::string::npos) << "one mark, for the one unsettled run";
  const std::size_t row = h.rfind("<tr>", at);
  EXPECT_NE(h.substr(row, at - row).find("busy000000000000"), std::string::npos)
      << "the mark is in the unsettled run's row";
}

TEST(Report, ImpossibleFitsSayWhyAndPrintNoNumber) {
  // Dry only: every Bo_loc is 0, so there is no slope and no Bo_c.
  const StudyDir d({{"dry0000000000000", 0, 0, 2000, 0.16, 0.0, {0, 0.60, 0, 0.61, 0, 0.59}}});
  d.report();
  const std::string h = d.html();
  std::size_t n = 0;
  for (auto at = h.find("no fit: "); at != std::string::npos; at = h.find("no fit: ", at + 1)) ++n;
  // φ0 free and φ0 fixed, each with the analysis's message, for the bulk band cells and for the
  // paper's selection (every band cell).
  EXPECT_EQ(n, 4u);
  EXPECT_NE(h.find("<td>159.11</td>"), std::string::npos) << "the paper's value is still shown";
  EXPECT_EQ(h.find(">nan<"), std::string::npos);
}

TEST(Report, UnknownStudyOrDirectoryThrows) {
  ReportOptions o;
  o.dir = (fs::temp_directory_path() / "wetdem_no_such_study_dir").string();
  EXPECT_THROW(write_study_report(o), std::runtime_error);
  const StudyDir d({{"dry0000000000000", 0, 0, 2000, 0.16, 0.0, {0, 0.6}}});
  o.dir = d.dir().string();
  o.study = "other";
  try {
    write_study_report(o);
    ADD_FAILURE() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no study 'other' (the catalogue has: fake)"),
              std::string::npos)
        << e.what();
  }
}

// A study with scene axes: each swept scene key is a column of the run table, after V.
TEST(Report, SceneColumnsInTheRunTable) {
  const StudyDir d({{"smallcell0000000", 0, 0, 2000, 0.016, 0.0, {0, 0.60, 0, 0.61, 0, 0.59}},
                    {"largecell0000000", 0, 0, 2000, 0.016, 0.0, {0, 0.60, 0, 0.61, 0, 0.59}}});
  {
    Catalogue cat = Catalogue::open((d.dir() / "catalogue.sqlite").string());
    cat.upsert_study("fake", "/studies/fake.toml", "[study]\n", "Bo = 9 gamma / ...",
                     {"cell.size_dp", "cell.walls"});
    for (auto [id, size] : {std::pair{"smallcell0000000", "[10, 24, 12]"}, std::pair{"largecell0000000", "[10, 41, 25]"}}) {
      CatalogueRun r = *cat.run(id);
      r.scene = {{"cell.size_dp", size}, {"cell.walls", "rough"}};
      cat.add_run("fake", 0, r);  // known: only its scene values are added
    }
  }
  d.report();
  const std::string h = d.html();
  EXPECT_NE(h.find("<th>V (m/s)</th><th><code>cell.size_dp</code></th><th><code>cell.walls</code></th><th>status</th>"),
            std::string::npos);
  EXPECT_NE(h.find("<td>0.016</td><td>[10, 24, 12]</td><td>rough</td>"), std::string::npos);
  EXPECT_NE(h.find("<td>0.016</td><td>[10, 41, 25]</td><td>rough</td>"), std::string::npos);
}

// The field window of the results and the report: the last complete one, else the last with
// samples (a run stopped by stop_when_stationary inside it), else the last.
TEST(Report, FieldWindowOfAStoppedRun) {
  const fs::path dir = fs::temp_directory_path() / fmt::format("wetdem_test_window_{}", ::getpid());
  fs::create_directories(dir);
  auto file = [&](double shear_time, std::vector<std::pair<double, std::int64_t>> windows) {
    const std::string path = (dir / "run.h5").string();
    fs::remove(path);
    RunFile rf = RunFile::create(path);
    rf.set_attribute("/stats", "simulated_shear_time", shear_time);
    for (std::size_t k = 0; k < windows.size(); ++k) {
      const std::string p = fmt::format("/fields/{}", k);
      rf.write_table(p + "/phi", {0.6}, 1, {});
      rf.set_attribute(p, "t1", windows[k].first);
      rf.set_attribute(p, "samples", windows[k].second);
    }
    rf.commit();
    return last_field_window(path);
  };
  EXPECT_EQ(file(2.0, {{1.0, 10}, {2.0, 10}}), 1);  // ran to the end: the last
  EXPECT_EQ(file(1.5, {{1.0, 10}, {2.0, 5}}), 0);   // stopped inside the second: the first, complete
  EXPECT_EQ(file(0.7, {{1.0, 4}, {2.0, 0}}), 0);    // stopped inside the first: the one sampled
  EXPECT_EQ(file(0.2, {{1.0, 0}, {2.0, 0}}), 1);    // nothing sampled: the last, as before
  fs::remove_all(dir);
}

TEST(Report, FindingsTableFirstAndAsCsv) {
  // The equal-Bo study of the first test (slow shear only): the findings table opens the page,
  // findings.csv next to it holds every row (4 per-speed rows at each paper speed, 1 collapse
  // group, 2 fast-against-slow, 2 Bo_c, the order: 14), each figure it names is a file there.
  const StudyDir d(
      {{"dry0000000000000", 0, 0, 2000, 0.016, 0.0, {0, 0.60, 0, 0.61, 0, 0.59}},
       {"wet2000000000000", 8.564, 0.08, 2000, 0.016, 0.02, {8, 0.55, 9, 0.54, 10, 0.53}},
       {"wet0850000000000", 8.564, 0.034, 850, 0.016, 0.021, {8, 0.56, 9, 0.54, 11, 0.52}}});
  const ReportOutcome out = d.report();
  EXPECT_EQ(out.findings_csv, (d.dir() / "report" / "findings.csv").string());
  std::istringstream csv(read(out.findings_csv));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "id,finding,paper,quantity,wetdem,value,lo,hi,n,verdict,reason,figure");
  std::vector<std::string> ids;
  while (std::getline(csv, line)) {
    ids.push_back(line.substr(0, line.find(',')));
    const std::string figure = line.substr(line.rfind(',') + 1);
    if (figure.ends_with(".svg")) {
      EXPECT_TRUE(fs::exists(d.dir() / "report" / figure)) << figure << " named by " << ids.back();
    }
  }
  ASSERT_EQ(ids.size(), 14u);
  EXPECT_EQ(ids[6], "collapse_V0.016_Bo8.564");
  EXPECT_EQ(ids[0], "dry_flat_V0.016");
  const std::string h = d.html();
  const std::size_t table = h.find("<h2 id=\"findings\">");
  ASSERT_NE(table, std::string::npos);
  EXPECT_LT(table, h.find("<h2 id=\"area\">")) << "the findings come first";
  for (const std::string& id : ids)
    EXPECT_NE(h.find("<tr id=\"finding-" + id + "\">"), std::string::npos) << id;
  // A row links the figure that shows it, which carries that id.
  EXPECT_NE(h.find("<a href=\"#area_V0.016\">"), std::string::npos);
  EXPECT_NE(h.find("<figure id=\"area_V0.016\">"), std::string::npos);
  // The fast rows are not measured, and the missing data say so.
  EXPECT_NE(h.find("finding dry_flat_V0.16 not measured: no run at this V"), std::string::npos);
}

TEST(Report, CatalogueStudyRecord) {
  const StudyDir d({});
  const Catalogue cat = Catalogue::open((d.dir() / "catalogue.sqlite").string());
  const auto s = cat.study("fake");
  ASSERT_TRUE(s.has_value());
  EXPECT_EQ(s->file, "/studies/fake.toml");
  EXPECT_EQ(s->text.rfind("[study]\n", 0), 0u);
  EXPECT_EQ(s->convention, "Bo = 9 gamma / ...");
  EXPECT_FALSE(s->created.empty());
  EXPECT_FALSE(cat.study("nope").has_value());
}

}  // namespace
}  // namespace wetdem
