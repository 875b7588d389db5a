#pragma once
// The TOML input of scene files (engine/scene_reader.cpp) and study files (study/study_file.cpp):
// one schema check, typed getters with range checks and the --set override plumbing, so that both
// answer bad input with the same one-line messages, "file:line:column: key: what was expected"
// (InputError, exit code 2 on the command line). A value that came from --set is located by its
// expression instead, since it has no line in the file.
#include <toml++/toml.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/scene.hpp"
#include "engine/vec3.hpp"

namespace wetdem::input {

using Keys = std::vector<std::string_view>;

std::size_t levenshtein(std::string_view a, std::string_view b);
// " (did you mean 'x'?)" for the closest near miss (edit distance <= 2, or a prefix), else "".
std::string did_you_mean(std::string_view key, const Keys& known);
// "a, b, c", at most max_items of them, then "... (N in all)"; "none" when empty.
std::string join(const std::vector<std::string>& items, std::size_t max_items = 10);
// "a table", "an integer", ...
std::string type_name(const toml::node& n);
// The value as the user wrote it, for "got ..." (integers stay integers).
std::string show(const toml::node& n);
// "file:line:column", the --set expression, or the file alone for a node no parser made.
std::string location(const toml::source_region& s, const std::string& file);
// Where a value was first given, for "duplicate" messages: "(first at line 3)".
std::string first_at(const toml::node& n);

struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_closed = true, hi_closed = true;

  bool contains(double x) const {
    return (lo_closed ? x >= lo : x > lo) && (hi_closed ? x <= hi : x < hi);
  }
  std::string text() const;  // " > 0", " in (-1, 0.5)", "" for any number
};
inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr Range kAny{};
inline constexpr Range kPositive{0, kInf, false, true};
inline constexpr Range kNonNegative{0, kInf, true, true};

// One table of a file: typed getters with range checks, and messages that name the key as
// "path.key" and the place of the offending node. Unknown keys are rejected on construction.
class Reader {
 public:
  // path: key prefix in messages ("material"); header: how the table is written ("[[material]]");
  // file: outlives the reader.
  Reader(const toml::table& table, std::string path, std::string header, const Keys& keys,
         const std::string& file);

  const toml::table& table() const { return t_; }
  const toml::node* node(std::string_view key) const { return t_.get(key); }
  std::string key_name(std::string_view key) const;
  std::string where() const { return location(t_.source(), file_); }

  [[noreturn]] void fail(const toml::node& n, std::string_view key, std::string_view what) const;
  [[noreturn]] void missing(std::string_view key, std::string_view why = {}) const;
  template <class T>
  T require(std::optional<T> v, std::string_view key) const {
    if (!v) missing(key);
    return *v;
  }

  double to_number(const toml::node& n, std::string_view key, Range r) const;
  std::optional<double> maybe_number(std::string_view key, Range r = kAny) const;
  double number(std::string_view key, Range r) const { return require(maybe_number(key, r), key); }
  double number(std::string_view key, double def, Range r) const {
    return maybe_number(key, r).value_or(def);
  }
  // A number or a non-empty array of numbers; empty when the key is absent.
  std::vector<double> numbers(std::string_view key, Range r) const;
  std::optional<std::int64_t> maybe_integer(std::string_view key, Range r = kAny) const;
  std::optional<std::string> maybe_string(std::string_view key) const;
  std::optional<bool> maybe_boolean(std::string_view key) const;

  // An array of exactly 3 elements, each read by `element(k, node, "key[k]")`.
  template <class F>
  const toml::array* triple(std::string_view key, std::string_view what, F&& element) const {
    const toml::array* a = array_of_3(key, what);
    if (a)
      for (int k = 0; k < 3; ++k)
        element(k, *a->get(static_cast<std::size_t>(k)), indexed(key, static_cast<std::size_t>(k)));
    return a;
  }
  std::optional<Vec3> maybe_vec3(std::string_view key) const;
  Vec3 vec3(std::string_view key) const { return require(maybe_vec3(key), key); }
  Vec3 vec3(std::string_view key, Vec3 def) const { return maybe_vec3(key).value_or(def); }

 private:
  void reject_unknown(const Keys& keys) const;
  const toml::array* array_of_3(std::string_view key, std::string_view what) const;
  static std::string indexed(std::string_view key, std::size_t k);

  const toml::table& t_;
  std::string path_, header_;
  const std::string& file_;
};

// The tables of an array of tables ([[material]] ...), empty when the key is absent.
std::vector<const toml::table*> tables_of(const Reader& parent, std::string_view key);
// The sub-table [parent.key], null when absent.
const toml::table* table_of(const Reader& parent, std::string_view key);

// The whole file; InputError "PATH: cannot read WHAT" (a directory, missing, unreadable).
std::string read_text_file(const std::string& path, std::string_view what);
// toml::parse with its syntax errors as one-line InputErrors at their place.
toml::table parse_toml(const std::string& text, const std::string& name);

// ---- --set PATH=VALUE overrides ------------------------------------------------------------

std::string trim(std::string_view s);
// The expression's name in messages: "--set EXPR", on one line whatever the shell passed.
std::string override_where(const std::string& expr);
// PATH and VALUE of "PATH=VALUE" (trimmed), PATH split at its dots; nullopt without '='.
struct OverrideExpr {
  std::vector<std::string> parts;
  std::string value;
};
std::optional<OverrideExpr> split_override(const std::string& expr);
// parent[name], a table created (located at the expression) when absent; InputError when the
// file has a non-table there.
toml::table& child_table(toml::table& parent, const std::string& name, const std::string& where);
// target[key] = VALUE parsed as TOML under the expression's name (so that a bad value is reported
// against it); a bare word that is not TOML is a string (quotes are a nuisance on a command line).
void set_override_value(toml::table& target, const std::string& key, const std::string& value,
                        const std::string& where);

}  // namespace wetdem::input
