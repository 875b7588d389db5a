// The TOML input helpers shared by the scene and study readers (engine/toml_input.hpp).
#include "engine/toml_input.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

namespace wetdem::input {

std::size_t levenshtein(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

std::string did_you_mean(std::string_view key, const Keys& known) {
  std::string_view best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (auto k : known) {
    const std::size_t d = levenshtein(key, k);
    const bool near = (d <= 2 && d < key.size()) ||
                      (key.size() >= 3 && (k.starts_with(key) || key.starts_with(k)));
    if (near && d < best_d) best = k, best_d = d;
  }
  return best.empty() ? std::string{} : fmt::format(" (did you mean '{}'?)", best);
}

std::string join(const std::vector<std::string>& items, std::size_t max_items) {
  std::string out;
  for (std::size_t i = 0; i < items.size() && i < max_items; ++i) out += (i ? ", " : "") + items[i];
  if (items.size() > max_items) out += fmt::format(", ... ({} in all)", items.size());
  return out.empty() ? "none" : out;
}

std::string type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::table:
      return "a table";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::string:
      return "a string";
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    default:
      return "a date/time";
  }
}

std::string show(const toml::node& n) {
  if (auto i = n.as_integer()) return fmt::format("{}", i->get());
  if (auto f = n.as_floating_point()) return fmt::format("{}", f->get());
  if (auto s = n.as_string()) return fmt::format("\"{}\"", s->get());
  std::ostringstream os;
  n.visit([&](const auto& v) { os << v; });
  return os.str();
}

std::string location(const toml::source_region& s, const std::string& file) {
  if (s.path && s.path->starts_with("--set ")) return *s.path;
  if (s.begin.line == 0) return file;  // not from a parser: no better place to name
  return fmt::format("{}:{}:{}", s.path ? *s.path : file, s.begin.line, s.begin.column);
}

std::string first_at(const toml::node& n) {
  const auto& s = n.source();
  if (s.path && s.path->starts_with("--set ")) return fmt::format("(first set by {})", *s.path);
  return fmt::format("(first at line {})", s.begin.line);
}

std::string Range::text() const {
  if (std::isinf(lo) && std::isinf(hi)) return "";
  if (std::isinf(hi)) return fmt::format(" {} {}", lo_closed ? ">=" : ">", lo);
  if (std::isinf(lo)) return fmt::format(" {} {}", hi_closed ? "<=" : "<", hi);
  return fmt::format(" in {}{}, {}{}", lo_closed ? '[' : '(', lo, hi, hi_closed ? ']' : ')');
}

// ---- Reader ---------------------------------------------------------------------------------

Reader::Reader(const toml::table& table, std::string path, std::string header, const Keys& keys,
               const std::string& file)
    : t_(table), path_(std::move(path)), header_(std::move(header)), file_(file) {
  reject_unknown(keys);
}

std::string Reader::key_name(std::string_view key) const {
  return path_.empty() ? std::string(key) : fmt::format("{}.{}", path_, key);
}

void Reader::fail(const toml::node& n, std::string_view key, std::string_view what) const {
  throw InputError(fmt::format("{}: {}: {}", location(n.source(), file_), key_name(key), what));
}

void Reader::missing(std::string_view key, std::string_view why) const {
  throw InputError(fmt::format("{}: {}: missing required key '{}'{}", where(), header_, key, why));
}

double Reader::to_number(const toml::node& n, std::string_view key, Range r) const {
  double x;
  if (auto i = n.as_integer())
    x = static_cast<double>(i->get());
  else if (auto f = n.as_floating_point())
    x = f->get();
  else
    fail(n, key, fmt::format("expected a number{}, got {}", r.text(), type_name(n)));
  if (!std::isfinite(x) || !r.contains(x))
    fail(n, key,
         fmt::format("expected a {}number{}, got {}", std::isfinite(x) ? "" : "finite ", r.text(),
                     show(n)));
  return x;
}

std::optional<double> Reader::maybe_number(std::string_view key, Range r) const {
  if (auto n = node(key)) return to_number(*n, key, r);
  return std::nullopt;
}

std::vector<double> Reader::numbers(std::string_view key, Range r) const {
  std::vector<double> out;
  const toml::node* n = node(key);
  if (!n) return out;
  if (const toml::array* a = n->as_array()) {
    if (a->empty()) fail(*n, key, fmt::format("expected a non-empty array of numbers{}", r.text()));
    for (std::size_t k = 0; k < a->size(); ++k)
      out.push_back(to_number(*a->get(k), indexed(key, k), r));
  } else {
    out.push_back(to_number(*n, key, r));
  }
  return out;
}

std::optional<std::int64_t> Reader::maybe_integer(std::string_view key, Range r) const {
  auto n = node(key);
  if (!n) return std::nullopt;
  auto i = n->as_integer();
  if (!i) fail(*n, key, fmt::format("expected an integer{}, got {}", r.text(), type_name(*n)));
  if (!r.contains(static_cast<double>(i->get())))
    fail(*n, key, fmt::format("expected an integer{}, got {}", r.text(), i->get()));
  return i->get();
}

std::optional<std::string> Reader::maybe_string(std::string_view key) const {
  auto n = node(key);
  if (!n) return std::nullopt;
  if (!n->is_string()) fail(*n, key, fmt::format("expected a string, got {}", type_name(*n)));
  return n->as_string()->get();
}

std::optional<bool> Reader::maybe_boolean(std::string_view key) const {
  auto n = node(key);
  if (!n) return std::nullopt;
  if (!n->is_boolean()) fail(*n, key, fmt::format("expected true or false, got {}", type_name(*n)));
  return n->as_boolean()->get();
}

const toml::array* Reader::array_of_3(std::string_view key, std::string_view what) const {
  auto n = node(key);
  if (!n) return nullptr;
  auto a = n->as_array();
  if (!a) fail(*n, key, fmt::format("expected an array of 3 {}, got {}", what, type_name(*n)));
  if (a->size() != 3)
    fail(*n, key,
         fmt::format("expected an array of 3 {}, got {} element{}", what, a->size(),
                     a->size() == 1 ? "" : "s"));
  return a;
}

std::string Reader::indexed(std::string_view key, std::size_t k) {
  return fmt::format("{}[{}]", key, k);
}

std::optional<Vec3> Reader::maybe_vec3(std::string_view key) const {
  Vec3 v;
  if (!triple(key, "numbers", [&](int k, const toml::node& e, const std::string& name) {
        v[k] = to_number(e, name, kAny);
      }))
    return std::nullopt;
  return v;
}

// Unknown keys are reported before anything is read: a misspelt key would otherwise surface as a
// less helpful "missing required key". The first one in the file is reported.
void Reader::reject_unknown(const Keys& keys) const {
  const toml::key* first = nullptr;
  for (auto&& [k, v] : t_) {
    if (std::find(keys.begin(), keys.end(), k.str()) != keys.end()) continue;
    const auto& s = k.source().begin;
    if (!first || s.line < first->source().begin.line ||
        (s.line == first->source().begin.line && s.column < first->source().begin.column))
      first = &k;
  }
  if (!first) return;
  throw InputError(fmt::format("{}: {}: unknown key '{}'{}", location(first->source(), file_),
                               path_.empty() ? "top level" : path_, first->str(),
                               did_you_mean(first->str(), keys)));
}

std::vector<const toml::table*> tables_of(const Reader& parent, std::string_view key) {
  std::vector<const toml::table*> out;
  auto n = parent.node(key);
  if (!n) return out;
  auto a = n->as_array();
  if (a && a->empty()) return out;
  if (!a || !a->is_array_of_tables())
    parent.fail(*n, key,
                fmt::format("expected an array of tables [[{}]], got {}", parent.key_name(key),
                            a ? "an array of values" : type_name(*n)));
  for (auto& e : *a) out.push_back(e.as_table());
  return out;
}

const toml::table* table_of(const Reader& parent, std::string_view key) {
  auto n = parent.node(key);
  if (n && !n->is_table())
    parent.fail(*n, key,
                fmt::format("expected a table [{}], got {}", parent.key_name(key), type_name(*n)));
  return n ? n->as_table() : nullptr;
}

// ---- files ----------------------------------------------------------------------------------

std::string read_text_file(const std::string& path, std::string_view what) {
  std::error_code ec;
  std::ifstream in(path, std::ios::binary);
  if (!in || std::filesystem::is_directory(path, ec))
    throw InputError(fmt::format("{}: cannot read {}", path, what));
  std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (in.bad()) throw InputError(fmt::format("{}: cannot read {}", path, what));
  return text;
}

toml::table parse_toml(const std::string& text, const std::string& name) {
  try {
    return toml::parse(std::string_view(text), std::string_view(name));
  } catch (const toml::parse_error& e) {
    std::string what(e.description());
    std::replace(what.begin(), what.end(), '\n', ' ');
    throw InputError(fmt::format("{}:{}:{}: TOML syntax error: {}", name, e.source().begin.line,
                                 e.source().begin.column, what));
  }
}

// ---- overrides ------------------------------------------------------------------------------

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  return std::string(s.substr(b, s.find_last_not_of(" \t") - b + 1));
}

std::string override_where(const std::string& expr) {
  std::string where = "--set " + expr;
  for (auto at = where.find('\n'); at != std::string::npos; at = where.find('\n', at))
    where.replace(at, 1, "\\n");
  return where;
}

std::optional<OverrideExpr> split_override(const std::string& expr) {
  const auto eq = expr.find('=');
  if (eq == std::string::npos) return std::nullopt;
  OverrideExpr o;
  const std::string path = trim(std::string_view(expr).substr(0, eq));
  o.value = trim(std::string_view(expr).substr(eq + 1));
  for (std::size_t b = 0;;) {
    const auto e = path.find('.', b);
    o.parts.push_back(path.substr(b, e == std::string::npos ? e : e - b));
    if (e == std::string::npos) break;
    b = e + 1;
  }
  return o;
}

toml::table& child_table(toml::table& parent, const std::string& name, const std::string& where) {
  // Parsed rather than constructed, so that the new table is located at the expression.
  if (!parent.contains(name))
    parent.insert(name,
                  std::move(*toml::parse(std::string_view("[" + name + "]"), std::string_view(where))
                                 .get_as<toml::table>(name)));
  toml::table* t = parent[name].as_table();
  if (!t) throw InputError(fmt::format("{}: '{}' in the file is not a table", where, name));
  return *t;
}

namespace {
bool is_bare_word(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
}
}  // namespace

void set_override_value(toml::table& target, const std::string& key, const std::string& value,
                        const std::string& where) {
  toml::table parsed;
  try {
    parsed = toml::parse(std::string_view("v = " + value), std::string_view(where));
  } catch (const toml::parse_error& e) {
    if (!is_bare_word(value))
      throw InputError(fmt::format("{}: cannot read '{}' as a TOML value ({})", where, value,
                                   e.description()));
    parsed = toml::parse(std::string_view("v = \"" + value + "\""), std::string_view(where));
  }
  if (parsed.size() != 1) throw InputError(fmt::format("{}: expected a single value", where));
  parsed.get("v")->visit([&](auto& v) { target.insert_or_assign(key, std::move(v)); });
}

}  // namespace wetdem::input
