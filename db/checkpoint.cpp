#include "db/checkpoint.hpp"

#include <fmt/format.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "db/run_file.hpp"

namespace wetdem {
namespace {

constexpr const char* kFormat = "wetdem-checkpoint-1";
constexpr const char* kState = "/state/";

// HDF5 guards its own structures, not the bytes of our data: the checksum catches an entry
// damaged on disk or a file spliced from two checkpoints, which would otherwise restore silently.
std::string checksum(const StateArchive& ar) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  auto mix = [&h](const void* data, std::size_t size) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < size; ++k) h = (h ^ b[k]) * 0x100000001b3ULL;
  };
  for (const auto& [name, values] : ar.entries()) {
    mix(name.data(), name.size() + 1);  // with the terminating 0: "ab"+"c" differs from "a"+"bc"
    const std::uint64_t n = values.size();
    mix(&n, sizeof n);
    mix(values.data(), values.size() * sizeof(double));
  }
  return fmt::format("{:016x}", h);
}

void check_name(const std::string& name) {
  bool empty_component = name.empty() || name.front() == '/' || name.back() == '/' ||
                         name.find("//") != std::string::npos;
  if (empty_component)
    throw std::invalid_argument(
        fmt::format("checkpoint: entry name '{}' has an empty path component", name));
}

}  // namespace

void write_checkpoint(const std::string& path, const StateArchive& ar,
                      const std::map<std::string, std::string>& attributes) {
  for (const auto& entry : ar.entries()) check_name(entry.first);
  RunFile f = RunFile::create(path);
  f.set_attribute("/", "format", kFormat);
  f.set_attribute("/", "checksum", checksum(ar));
  f.set_attribute("/", "entries", static_cast<std::int64_t>(ar.entries().size()));
  f.set_attribute("/", "attributes", static_cast<std::int64_t>(attributes.size()));
  for (const auto& [name, value] : attributes) f.set_attribute(kState, name, value);
  // Entries come in name order, so an entry "a" precedes "a/b": a name that is both an entry and
  // a group of entries is refused by RunFile ("exists and is not a group") instead of one of
  // them silently replacing the other.
  for (const auto& [name, values] : ar.entries()) f.write_table(kState + name, values, 1, {});
  f.commit(previous_checkpoint(path));
}

std::string previous_checkpoint(const std::string& path) {
  const std::filesystem::path p(path);
  return (p.parent_path() / (p.stem().string() + ".prev" + p.extension().string())).string();
}

std::map<std::string, std::string> read_checkpoint_attributes(const std::string& path) {
  verify_run_file(path);
  const auto root = read_string_attributes(path, "/");
  const auto format = root.find("format");
  if (format == root.end() || format->second != kFormat)
    throw std::runtime_error(fmt::format("{}: not a wetdem checkpoint", path));
  // Without attributes or entries there is no /state group to read them from.
  const auto expected = static_cast<std::size_t>(read_attribute(path, "/", "attributes"));
  if (expected == 0) return {};
  auto out = read_string_attributes(path, kState);
  if (out.size() != expected)
    throw std::runtime_error(
        fmt::format("{}: damaged checkpoint ({} of {} attributes)", path, out.size(), expected));
  return out;
}

StateArchive read_checkpoint(const std::string& path) {
  try {
    verify_run_file(path);  // truncation and damage anywhere in the file, with a clear message
    const auto root = read_string_attributes(path, "/");
    const auto format = root.find("format"), sum = root.find("checksum");
    if (format == root.end() || format->second != kFormat || sum == root.end())
      throw std::runtime_error(fmt::format("{}: not a wetdem checkpoint", path));
    StateArchive ar;
    const std::string state = kState;
    for (const std::string& dataset : list_datasets(path)) {
      if (dataset.compare(0, state.size(), state) != 0) continue;
      std::size_t n_cols = 0;
      std::vector<double> values = read_table(path, dataset, n_cols);
      if (n_cols != 1)
        throw std::runtime_error(fmt::format("{}: {} is not a checkpoint entry", path, dataset));
      ar.put(dataset.substr(state.size()), std::move(values));
    }
    const auto expected = static_cast<std::size_t>(read_attribute(path, "/", "entries"));
    if (ar.entries().size() != expected || checksum(ar) != sum->second)
      throw std::runtime_error(fmt::format("{}: damaged checkpoint ({} of {} entries, checksum {})",
                                           path, ar.entries().size(), expected,
                                           checksum(ar) == sum->second ? "matches" : "differs"));
    return ar;
  } catch (const std::runtime_error& e) {
    // Messages from the run-file layer already start with the file; others get it here.
    const std::string what = e.what();
    if (what.rfind(path + ":", 0) == 0) throw;
    throw std::runtime_error(fmt::format("{}: {}", path, what));
  }
}

}  // namespace wetdem
