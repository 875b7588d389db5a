// `wetdem snapshot RUN.h5 [--time T] --out FILE.svg`: a y–z view of a stored snapshot with the
// particles coloured by v_x (blue -V/2 ... red +V/2), as the paper's snapshot figures.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "cli/commands.hpp"
#include "common/atomic_file.hpp"
#include "reports/snapshot_figure.hpp"

namespace fs = std::filesystem;

namespace wetdem::cli {

CLI::App* add_snapshot_command(CLI::App& app, SnapshotOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "snapshot", "Draw a stored snapshot ([output.snapshots]) as an SVG y-z view coloured by v_x");
  cmd->add_option("file", o.file, "Run file")->required()->type_name("RUN.h5");
  cmd->add_option("--time", o.time, "Snapshot time in s (the nearest stored one; default: the last)");
  cmd->add_option("--out,-o", o.out, "SVG file to write")->required()->type_name("FILE.svg");
  return cmd;
}

int snapshot_command(const SnapshotOptions& o) {
  try {
    // The drawing is shared with the study report (reports/snapshot_figure.hpp).
    const SnapshotFrame frame = read_snapshot(o.file, o.time);
    const std::string svg = snapshot_svg(frame);
    const int best = frame.index;
    const double t_best = frame.time;
    const std::size_t n = frame.radius.size();

    write_file_atomic(o.out, svg);
    std::fprintf(stderr, "wetdem: snapshot %d (t = %.4g s, %zu particles) drawn to %s\n", best,
                 t_best, n, o.out.c_str());
    return kExitOk;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  }
}

}  // namespace wetdem::cli
