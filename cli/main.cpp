// The `wetdem` binary: subcommands over the engine and the run store. Exit codes in
// cli/commands.hpp; every command-line error exits with 2, --help and --version with 0.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <exception>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/commands.hpp"
#include "db/run_file.hpp"
#include "wetdem/version.hpp"

namespace wetdem::cli {

std::string shell_join(int argc, const char* const* argv) {
  std::string out;
  for (int i = 0; i < argc; ++i) {
    const std::string word = argv[i];
    const bool plain = !word.empty() && word.find_first_not_of(
                                            "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                                            "0123456789_@%+=:,./-[]") == std::string::npos;
    if (i) out += ' ';
    if (plain) {
      out += word;
      continue;
    }
    out += '\'';
    for (char c : word) {
      if (c == '\'')
        out += "'\\''";
      else
        out += c;
    }
    out += '\'';
  }
  return out;
}

std::string usage_lines(const CLI::App& command) {
  std::string name = command.get_name();
  for (const CLI::App* p = command.get_parent(); p; p = p->get_parent()) name = p->get_name() + " " + name;
  std::string usage = CLI::Formatter().make_usage(&command, name);
  while (!usage.empty() && usage.back() == '\n') usage.pop_back();
  return fmt::format("{}\nRun '{} --help' for more information.", usage, name);
}

CLI::App* add_export_command(CLI::App& app, ExportOptions& o) {
  CLI::App* cmd = app.add_subcommand(
      "export", "Print a dataset of a run file as CSV (without DATASET: list the datasets)");
  cmd->add_option("file", o.file, "Run file written by 'wetdem run' (DIR/run.h5)")
      ->required()
      ->type_name("FILE");
  cmd->add_option("dataset", o.dataset,
                  "Dataset path, e.g. /trace/7 (a table: CSV with a header row, numbers with 17 "
                  "significant digits) or /scene/text (printed as text)")
      ->type_name("DATASET");
  cmd->footer("Exit codes: 0 done, 2 no such file or dataset.");
  return cmd;
}

int export_command(const ExportOptions& o) {
  try {
    if (o.dataset.empty()) {
      for (const auto& name : list_datasets(o.file)) std::cout << name << '\n';
    } else {
      export_csv(o.file, o.dataset, std::cout);
    }
    std::cout.flush();
    if (!std::cout) throw std::runtime_error("cannot write to standard output");
    return kExitOk;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: %s\n", e.what());
    return kExitBadInput;
  }
}

}  // namespace wetdem::cli

int main(int argc, char** argv) {
  using namespace wetdem::cli;
  CLI::App app{
      "wetdem: discrete-element simulation of wet granular matter (Hertz-Mindlin "
      "contacts, rolling friction, Willett capillary bridges)",
      "wetdem"};
  app.set_version_flag("--version",
                       fmt::format("wetdem {} (git {})", wetdem::kVersion, wetdem::kGitCommit),
                       "Print the version and git commit and exit");
  app.require_subcommand(1);
  app.failure_message(CLI::FailureMessage::help);
  app.footer(
      "Examples:\n"
      "  wetdem run configs/example_drop.toml --out out/drop\n"
      "  wetdem run scene.toml --out out/wet --set material.beads.surface_tension=0.02\n"
      "  wetdem export out/drop/run.h5             # list the datasets\n"
      "  wetdem export out/drop/run.h5 /trace/13   # a particle trace as CSV\n"
      "  wetdem bench configs/reduced.toml --threads 2   # particle-steps per second\n"
      "  wetdem study run configs/studies/ci.toml --dir out/ci   # a campaign, resumable\n"
      "Run 'wetdem SUBCOMMAND --help' for the options of a subcommand.");

  RunOptions run;
  run.command_line = shell_join(argc, argv);
  ExportOptions exp;
  CLI::App* run_cmd = add_run_command(app, run);
  CLI::App* exp_cmd = add_export_command(app, exp);
  BenchOptions bench;
  CLI::App* bench_cmd = add_bench_command(app, bench);
  SnapshotOptions snap;
  CLI::App* snap_cmd = add_snapshot_command(app, snap);
  StudyOptions study;
  CLI::App* study_cmd = add_study_command(app, study);

  // CLI11 would report a mistyped subcommand only as "a subcommand is required".
  if (argc > 1 && argv[1][0] != '-' && argv[1] != run_cmd->get_name() &&
      argv[1] != exp_cmd->get_name() && argv[1] != bench_cmd->get_name() &&
      argv[1] != snap_cmd->get_name() && argv[1] != study_cmd->get_name()) {
    std::fprintf(stderr,
                 "wetdem: unknown subcommand '%s' (the subcommands are run, study, export, bench and snapshot)\n%s",
                 argv[1], app.help().c_str());
    return kExitBadInput;
  }

  // Likewise for `wetdem study SUBCOMMAND`.
  if (argc > 2 && argv[1] == study_cmd->get_name() && argv[2][0] != '-') {
    std::vector<std::string> names;
    for (const CLI::App* sub : study_cmd->get_subcommands([](const CLI::App*) { return true; }))
      names.push_back(sub->get_name());
    if (std::find(names.begin(), names.end(), argv[2]) == names.end()) {
      std::fprintf(stderr, "wetdem: unknown subcommand 'study %s' (the study subcommands are %s)\n%s\n",
                   argv[2], fmt::format("{}", fmt::join(names, ", ")).c_str(),
                   usage_lines(*study_cmd).c_str());
      return kExitBadInput;
    }
  }

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // CLI11's own codes (105, 106, 109, ...) are all "bad command line" here.
    return app.exit(e) == 0 ? kExitOk : kExitBadInput;
  }

  try {
    if (run_cmd->parsed()) return run_command(run);
    if (exp_cmd->parsed()) return export_command(exp);
    if (bench_cmd->parsed()) return bench_command(bench);
    if (snap_cmd->parsed()) return snapshot_command(snap);
    if (study_cmd->parsed()) return study_command(study);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wetdem: error: %s\n", e.what());
    return kExitError;
  }
  std::fputs(app.help().c_str(), stderr);
  return kExitBadInput;
}
