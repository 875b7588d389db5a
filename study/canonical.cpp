#include "study/canonical.hpp"

#include <fmt/format.h>

#include <cmath>
#include <iterator>
#include <optional>

namespace wetdem {
namespace {

// Shortest round-trip text of a double; -0 as 0 and any NaN as nan, so that equal physics gives
// equal text.
std::string num(double x) {
  if (std::isnan(x)) return "nan";
  if (x == 0) return "0";
  return fmt::format("{}", x);
}

std::string vec(const Vec3& v) { return fmt::format("[{}, {}, {}]", num(v.x), num(v.y), num(v.z)); }

std::string boolean(bool b) { return b ? "true" : "false"; }

std::string capillary(CapillaryForm f) {
  return f == CapillaryForm::willett2000 ? "\"willett2000\"" : "\"paper_printed\"";
}

class Writer {
 public:
  explicit Writer(std::string& out) : out_(out) {}
  void line(std::string_view key, std::string_view value) {
    fmt::format_to(std::back_inserter(out_), "{} = {}\n", key, value);
  }
  void number(std::string_view key, double x) { line(key, num(x)); }
  void integer(std::string_view key, std::int64_t i) { line(key, fmt::format("{}", i)); }
  void optional_number(std::string_view key, const std::optional<double>& x) {
    line(key, x ? num(*x) : "none");
  }

 private:
  std::string& out_;
};

void write_particles(Writer& w, const Scene& s) {
  w.integer("particles", static_cast<std::int64_t>(s.particles.size()));
  for (std::size_t k = 0; k < s.particles.size(); ++k) {
    const ParticleSpec& p = s.particles[k];
    const std::string at = fmt::format("particle.{}.", k);
    w.integer(at + "id", p.id);
    w.integer(at + "material", p.material);
    w.number(at + "radius", p.radius);
    w.line(at + "position", vec(p.position));
    w.line(at + "velocity", vec(p.velocity));
    w.line(at + "angular_velocity", vec(p.angular_velocity));
    w.line(at + "fixed", boolean(p.fixed));
  }
}

void write_walls(Writer& w, const Scene& s) {
  w.integer("walls", static_cast<std::int64_t>(s.walls.size()));
  for (std::size_t k = 0; k < s.walls.size(); ++k) {
    const WallSpec& x = s.walls[k];
    const std::string at = fmt::format("wall.{}.", k);
    w.line(at + "point", vec(x.point));
    w.line(at + "normal", vec(x.normal));
    w.line(at + "velocity", vec(x.velocity));
    w.integer(at + "material", x.material);
    w.line(at + "rigid", boolean(x.rigid));
    w.line(at + "bounds_min", vec(x.bounds_min));
    w.line(at + "bounds_max", vec(x.bounds_max));
  }
}

}  // namespace

std::string toml_quoted(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\')
      out += '\\', out += c;
    else if (u < 0x20 || u == 0x7f)
      out += fmt::format("\\u{:04x}", u);
    else
      out += c;
  }
  return out + "\"";
}

std::uint64_t fnv1a64(std::string_view bytes) {
  std::uint64_t h = 14695981039346656037ull;
  for (const char c : bytes) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ull;
  }
  return h;
}

std::string canonical_scene(const Scene& s) {
  std::string out;
  Writer w(out);
  w.integer("canonical", kCanonicalVersion);

  w.number("simulation.dt", s.dt);
  w.number("simulation.duration", s.duration);
  w.line("simulation.gravity", vec(s.gravity));
  w.line("simulation.periodic", fmt::format("[{}, {}, {}]", boolean(s.periodic[0]),
                                            boolean(s.periodic[1]), boolean(s.periodic[2])));
  w.line("domain.min", vec(s.domain_min));
  w.line("domain.max", vec(s.domain_max));
  w.optional_number("simulation.skin", s.skin);
  w.line("simulation.seed", fmt::format("{}", s.seed));
  w.line("simulation.sort", s.sort ? boolean(*s.sort) : "none");
  if (s.stop_when_stationary)
    w.line("simulation.stop_when_stationary",
           fmt::format("{{ window = {}, tolerance = {} }}", num(s.stop_when_stationary->window),
                       num(s.stop_when_stationary->tolerance)));
  else
    w.line("simulation.stop_when_stationary", "none");

  w.integer("materials", static_cast<std::int64_t>(s.materials.size()));
  for (std::size_t k = 0; k < s.materials.size(); ++k) {
    const Material& m = s.materials[k];
    const std::string at = fmt::format("material.{}.", k);
    w.line(at + "name", toml_quoted(m.name));
    w.number(at + "density", m.density);
    w.number(at + "youngs_modulus", m.youngs_modulus);
    w.number(at + "poisson_ratio", m.poisson_ratio);
    w.number(at + "damping_an", m.damping_an);
    w.number(at + "friction", m.friction);
    w.number(at + "rolling_friction", m.rolling_friction);
    w.number(at + "surface_tension", m.surface_tension);
    w.number(at + "contact_angle", m.contact_angle);
    w.number(at + "bridge_volume", m.bridge_volume);
    w.line(at + "capillary_form", capillary(m.capillary_form));
  }

  w.integer("pairs", static_cast<std::int64_t>(s.pairs.size()));
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    const PairOverride& p = s.pairs[k];
    const std::string at = fmt::format("pair.{}.", k);
    w.line(at + "materials", fmt::format("[{}, {}]", p.a, p.b));
    w.optional_number(at + "friction", p.friction);
    w.optional_number(at + "rolling_friction", p.rolling_friction);
    w.optional_number(at + "damping_an", p.damping_an);
    w.optional_number(at + "surface_tension", p.surface_tension);
    w.optional_number(at + "contact_angle", p.contact_angle);
    w.optional_number(at + "bridge_volume", p.bridge_volume);
    w.line(at + "capillary_form", p.capillary_form ? capillary(*p.capillary_form) : "none");
  }

  if (s.cell) {
    const CellSpec& c = *s.cell;
    w.line("cell.size_dp",
           fmt::format("[{}, {}, {}]", num(c.size_dp[0]), num(c.size_dp[1]), num(c.size_dp[2])));
    w.number("cell.fill_height_dp", c.fill_height_dp);
    w.number("cell.packing_efficiency", c.packing_efficiency);
    w.number("cell.diameter_min", c.diameter_min);
    w.number("cell.diameter_max", c.diameter_max);
    w.number("cell.v_shear", c.v_shear);
    w.integer("cell.material", c.material);
    w.line("cell.walls", c.rough_walls ? "\"rough\"" : "\"flat\"");
    w.line("cell.seed", fmt::format("{}", c.seed));
    w.number("cell.deposition.max_duration", c.deposition_max_duration);
    w.number("cell.deposition.until_rms_speed", c.until_rms_speed);
    w.number("cell.deposition.until_height_drift", c.until_height_drift);
    w.number("cell.deposition.dt", c.deposition_dt);
    // Written only when set: a wet-poured bed (the default, and every run before the key) keeps
    // its id.
    if (c.deposition_dry) w.line("cell.deposition.dry", "true");
  } else {
    w.line("cell", "none");
    write_particles(w, s);
    write_walls(w, s);
  }  // a cell's grains and walls are generated from the lines above (see the header)

  w.integer("traces", static_cast<std::int64_t>(s.traces.size()));
  for (std::size_t k = 0; k < s.traces.size(); ++k) {
    const std::string at = fmt::format("output.trace.{}.", k);
    w.integer(at + "particle", s.traces[k].particle);
    w.integer(at + "every", s.traces[k].every);
  }
  if (s.series) {
    w.number("output.series.every", s.series->every);
    w.number("output.series.bin_width_dp", s.series->bin_width_dp);
    w.integer("output.series.strips", s.series->strips);
  } else {
    w.line("output.series", "none");
  }
  if (s.snapshots) {
    std::string times = "[";
    for (std::size_t k = 0; k < s.snapshots->times.size(); ++k)
      times += (k ? ", " : "") + num(s.snapshots->times[k]);
    w.line("output.snapshots.times", times + "]");
  } else {
    w.line("output.snapshots", "none");
  }
  if (s.fields) {
    w.number("output.fields.cell_dp", s.fields->cell_dp);
    w.number("output.fields.every", s.fields->every);
    std::string windows = "[";
    for (std::size_t k = 0; k < s.fields->windows.size(); ++k)
      windows += fmt::format("{}[{}, {}]", k ? ", " : "", num(s.fields->windows[k][0]),
                             num(s.fields->windows[k][1]));
    w.line("output.fields.windows", windows + "]");
  } else {
    w.line("output.fields", "none");
  }
  return out;
}

std::string run_id(const Scene& scene) {
  return fmt::format("{:016x}", fnv1a64(canonical_scene(scene)));
}

}  // namespace wetdem
