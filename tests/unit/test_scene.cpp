// The scene reader: a valid scene resolves every field, --set overrides, and one test per class of
// bad input with the exact "file:line:column: key: ..." message (locations counted by hand from
// the scene text below).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "engine/restitution.hpp"
#include "engine/scene.hpp"

namespace wetdem {
namespace {

// Line numbers are part of the tests: keep the text as it is, and change it with `edit`.
const std::string kScene = R"([simulation]
dt = 1e-8
duration = 2e-3
gravity = [0, 0, -9]
skin = 1e-4
seed = 7

[[material]]
name = "glass"
density = 2500
effective_modulus = 5e6
poisson_ratio = 0.3
restitution = 0.8
restitution_velocity = 0.5
friction = 0.1
rolling_friction = 0.005
surface_tension = 0.02
contact_angle_deg = 20
bridge_volume = 1e-10
capillary_form = "paper_printed"

[[material]]
name = "steel"
density = 7800
youngs_modulus = 2e11
poisson_ratio = 0.29
damping_an = 1e-6

[[pair]]
materials = ["glass", "steel"]
friction = 0.2
contact_angle_deg = 30

[[particle]]
id = 3
material = "glass"
radius = 1e-3
position = [0, 0, 0]
velocity = [0.1, 0, 0]

[[particle]]
id = 4
material = "glass"
radius = 1.5e-3
position = [0.005, 0, 0]

[[particle]]
id = 5
material = "steel"
radius = 2e-3
position = [0.01, 0, 0]
fixed = true

[[wall]]
point = [0, 0, -0.01]
normal = [0, 0, 2]
material = "steel"

[[wall]]
point = [0, 0, 0.01]
normal = [0, 0, -1]
rigid = true

[[output.trace]]
particle = 5
every = 10
)";

// kScene with the one occurrence of `from` replaced by `to`.
std::string edit(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos || text.find(from, at + 1) != std::string::npos) {
    ADD_FAILURE() << "'" << from << "' is not in the scene exactly once";
    return text;
  }
  return text.replace(at, from.size(), to);
}

// The message of the InputError that parsing throws, or a marker that none was thrown.
std::string error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse_scene(text, "s.toml", overrides);
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.find('\n'), std::string::npos) << "message is not one line: " << what;
    return what;
  }
  return "(no error)";
}

double rel(double a, double b) { return std::abs(a - b) / std::abs(b); }

TEST(Scene, ValidSceneResolvesAllFields) {
  const Scene s = parse_scene(kScene, "s.toml");
  EXPECT_EQ(s.file, "s.toml");  // the name given, for messages
  EXPECT_EQ(s.dt, 1e-8);
  EXPECT_EQ(s.duration, 2e-3);
  EXPECT_EQ(s.gravity, Vec3(0, 0, -9));  // integers accepted as numbers
  EXPECT_EQ(s.periodic, (std::array<bool, 3>{false, false, false}));  // default
  ASSERT_TRUE(s.skin.has_value());
  EXPECT_EQ(*s.skin, 1e-4);
  EXPECT_EQ(s.seed, 7u);

  ASSERT_EQ(s.materials.size(), 2u);
  ASSERT_EQ(s.damping_sources.size(), 2u);  // parallel to materials
  const Material& glass = s.materials[0];
  EXPECT_EQ(glass.name, "glass");
  EXPECT_EQ(glass.density, 2500.0);  // an integer in the file
  // E from E*: E = 2 (1 - nu^2) E* (PHYSICS.md §2), and back.
  EXPECT_LT(rel(glass.youngs_modulus, 2.0 * (1.0 - 0.3 * 0.3) * 5e6), 1e-12);
  EXPECT_LT(rel(glass.effective_modulus(), 5e6), 1e-12);
  EXPECT_EQ(glass.poisson_ratio, 0.3);
  EXPECT_EQ(glass.friction, 0.1);
  EXPECT_EQ(glass.rolling_friction, 0.005);
  EXPECT_EQ(glass.surface_tension, 0.02);
  EXPECT_LT(rel(glass.contact_angle, 20.0 * std::numbers::pi / 180.0), 1e-15);  // degrees -> rad
  EXPECT_EQ(glass.bridge_volume, 1e-10);
  EXPECT_EQ(glass.capillary_form, CapillaryForm::paper_printed);

  // Restitution 0.8 at 0.5 m/s: the reference pair is two glass spheres of the mean glass radius
  // (1e-3 and 1.5e-3 -> 1.25e-3), and the solved A_n gives e back.
  const DampingSource& src = s.damping_sources[0];
  EXPECT_TRUE(src.from_restitution);
  EXPECT_EQ(src.restitution, 0.8);
  EXPECT_EQ(src.restitution_velocity, 0.5);
  EXPECT_LT(rel(src.reference_radius, 1.25e-3), 1e-15);
  EXPECT_GT(glass.damping_an, 0.0);
  const double r = 1.25e-3, m = 4.0 / 3.0 * std::numbers::pi * 2500 * r * r * r;
  EXPECT_NEAR(restitution_coefficient(glass.damping_an, 0.5, m / 2, r / 2, 5e6), 0.8, 1e-6);

  const Material& steel = s.materials[1];
  EXPECT_EQ(steel.youngs_modulus, 2e11);                // given directly
  EXPECT_EQ(steel.damping_an, 1e-6);                    // given directly ...
  EXPECT_FALSE(s.damping_sources[1].from_restitution);  // ... and recorded so
  EXPECT_EQ(steel.friction, 0.0);                       // defaults
  EXPECT_EQ(steel.surface_tension, 0.0);
  EXPECT_EQ(steel.contact_angle, 0.0);
  EXPECT_EQ(steel.capillary_form, CapillaryForm::willett2000);

  ASSERT_EQ(s.pairs.size(), 1u);
  const PairOverride& p = s.pairs[0];
  EXPECT_EQ(p.a, 0);  // material names -> indices
  EXPECT_EQ(p.b, 1);
  EXPECT_EQ(p.friction, 0.2);
  ASSERT_TRUE(p.contact_angle.has_value());
  EXPECT_LT(rel(*p.contact_angle, std::numbers::pi / 6.0), 1e-15);  // 30 degrees in radians
  EXPECT_FALSE(p.rolling_friction.has_value());                     // not given: mixed
  EXPECT_FALSE(p.capillary_form.has_value());

  ASSERT_EQ(s.particles.size(), 3u);
  EXPECT_EQ(s.particles[0].id, 3);
  EXPECT_EQ(s.particles[0].material, 0);
  EXPECT_EQ(s.particles[0].radius, 1e-3);
  EXPECT_EQ(s.particles[0].velocity, Vec3(0.1, 0, 0));
  EXPECT_EQ(s.particles[0].angular_velocity, Vec3());  // default 0
  EXPECT_FALSE(s.particles[0].fixed);
  EXPECT_EQ(s.particles[2].id, 5);
  EXPECT_EQ(s.particles[2].material, 1);
  EXPECT_EQ(s.particles[2].position, Vec3(0.01, 0, 0));
  EXPECT_TRUE(s.particles[2].fixed);

  ASSERT_EQ(s.walls.size(), 2u);
  EXPECT_EQ(s.walls[0].normal, Vec3(0, 0, 1));  // [0, 0, 2] normalised
  EXPECT_EQ(s.walls[0].point, Vec3(0, 0, -0.01));
  EXPECT_EQ(s.walls[0].velocity, Vec3());
  EXPECT_EQ(s.walls[0].material, 1);
  EXPECT_FALSE(s.walls[0].rigid);
  EXPECT_EQ(s.walls[1].material, -1);  // rigid: no material of its own
  EXPECT_TRUE(s.walls[1].rigid);

  ASSERT_EQ(s.traces.size(), 1u);
  EXPECT_EQ(s.traces[0].particle, 5);
  EXPECT_EQ(s.traces[0].every, 10);
}

TEST(Scene, DefaultsOfAMinimalScene) {
  const Scene s = parse_scene(R"([simulation]
dt = 1e-8
duration = 1
[[material]]
name = "m"
density = 1000
youngs_modulus = 1e7
poisson_ratio = 0.25
[[particle]]
id = 0
material = "m"
radius = 0.001
position = [0, 0, 0]
[[wall]]
point = [0, 0, 0]
normal = [0, 1, 0]
[[output.trace]]
particle = 0
)",
                              "min.toml");
  EXPECT_EQ(s.gravity, Vec3(0, 0, -9.81));  // default gravity
  EXPECT_FALSE(s.skin.has_value());         // no skin given: the engine chooses
  EXPECT_EQ(s.seed, 1u);
  EXPECT_EQ(s.materials[0].damping_an, 0.0);  // neither restitution nor damping_an: undamped
  EXPECT_FALSE(s.damping_sources[0].from_restitution);
  EXPECT_EQ(s.walls[0].material, -1);  // neither material nor rigid: the particle's own
  EXPECT_FALSE(s.walls[0].rigid);
  EXPECT_EQ(s.traces[0].every, 1);
}

TEST(Scene, PeriodicDomain) {
  const std::string text = edit(kScene, "seed = 7\n",
                                "periodic = [true, false, true]\n[domain]\nmin = [-1, -1, -1]\n"
                                "max = [1, 1, 1]\n");
  const Scene s = parse_scene(text, "s.toml");
  EXPECT_EQ(s.periodic, (std::array<bool, 3>{true, false, true}));
  EXPECT_EQ(s.domain_min, Vec3(-1, -1, -1));
  EXPECT_EQ(s.domain_max, Vec3(1, 1, 1));
  // A grain must not meet its own image: the length must exceed 2 (2 R_max + s_c + skin), with
  // R_max = 2 mm, skin = 0.1 mm and s_c the longest bridge (V_b = 1e-10 m^3: below 1 mm).
  const double range = interaction_range(s);
  EXPECT_GT(range, 4e-3 + 1e-4);
  EXPECT_LT(range, 4e-3 + 1e-4 + 1e-3);
  EXPECT_EQ(error_of(text, {"domain.min=[0, -1, -1]", "domain.max=[0.009, 1, 1]"}),
            fmt::format("--set domain.max=[0.009, 1, 1]: domain.max: expected a periodic length "
                        "along x of more than twice the interaction range, 2 (2 R_max + s_c + skin) "
                        "= {:.6g} m, got 0.009 m",
                        2 * range));
}

TEST(Scene, RestitutionRadiusGiven) {
  // An explicit reference radius replaces the mean particle radius.
  const Scene s = parse_scene(edit(kScene, "restitution_velocity = 0.5\n",
                                   "restitution_velocity = 0.5\nrestitution_radius = 0.01\n"),
                              "s.toml");
  EXPECT_EQ(s.damping_sources[0].reference_radius, 0.01);
  const double r = 0.01, m = 4.0 / 3.0 * std::numbers::pi * 2500 * r * r * r;
  EXPECT_NEAR(restitution_coefficient(s.materials[0].damping_an, 0.5, m / 2, r / 2, 5e6), 0.8,
              1e-6);
}

TEST(Scene, Overrides) {
  const Scene s = parse_scene(kScene, "s.toml",
                              {"simulation.dt=2e-9", "simulation.gravity=[0, 0, 0]",
                               "material.steel.surface_tension=0.05",  // absent from the file
                               "material.steel.bridge_volume=2e-10",
                               "material.glass.capillary_form=willett2000",  // bare word
                               "particle.4.radius=1.2e-3", "wall.1.normal=[1, 0, 0]",
                               "pair.0.friction=0.3", "output.trace.0.every=3"});
  EXPECT_EQ(s.dt, 2e-9);
  EXPECT_EQ(s.gravity, Vec3(0, 0, 0));              // an array value
  EXPECT_EQ(s.materials[1].surface_tension, 0.05);  // inserted
  EXPECT_EQ(s.materials[1].bridge_volume, 2e-10);
  EXPECT_EQ(s.materials[0].capillary_form, CapillaryForm::willett2000);  // was paper_printed
  EXPECT_EQ(s.particles[1].radius, 1.2e-3);  // particle addressed by id 4, not by index
  EXPECT_LT(rel(s.damping_sources[0].reference_radius, 1.1e-3), 1e-15);  // mean radius updated
  EXPECT_EQ(s.walls[1].normal, Vec3(1, 0, 0));
  EXPECT_EQ(s.pairs[0].friction, 0.3);
  EXPECT_EQ(s.traces[0].every, 3);

  // Scene::text is the scene as run: reading it back gives the overridden values.
  const Scene again = parse_scene(s.text, "text.toml");
  EXPECT_EQ(again.dt, 2e-9);
  EXPECT_EQ(again.materials[1].surface_tension, 0.05);
  EXPECT_EQ(again.materials[0].capillary_form, CapillaryForm::willett2000);
  EXPECT_EQ(again.particles[1].radius, 1.2e-3);
}

TEST(Scene, OverrideIsValidated) {
  // An overridden value is checked like one in the file, and located by its expression.
  EXPECT_EQ(error_of(kScene, {"simulation.dt=-1"}),
            "--set simulation.dt=-1: simulation.dt: expected a number > 0, got -1");
  // surface_tension > 0 on steel now needs a bridge volume: reported at steel's table (line 22).
  EXPECT_EQ(error_of(kScene, {"material.steel.surface_tension=0.05"}),
            "s.toml:22:1: [[material]]: missing required key 'bridge_volume' (needed when "
            "surface_tension > 0)");
  // A bare word where a number is expected is a string, and says so.
  EXPECT_EQ(error_of(kScene, {"particle.3.radius=big"}),
            "--set particle.3.radius=big: particle.radius: expected a number > 0, got a string");
}

TEST(Scene, OverrideOfUnknownKey) {
  // The key is checked against the schema, with a suggestion.
  EXPECT_EQ(error_of(kScene, {"simulation.dtt=1"}),
            "--set simulation.dtt=1: unknown key 'dtt' in [simulation] (did you mean 'dt'?)");
  EXPECT_EQ(error_of(kScene, {"material.glass.densty=1"}),
            "--set material.glass.densty=1: unknown key 'densty' in [[material]] (did you mean "
            "'density'?)");
  EXPECT_EQ(error_of(kScene, {"simulaton.dt=1"}),
            "--set simulaton.dt=1: unknown table 'simulaton' (did you mean 'simulation'?)");
}

TEST(Scene, OverrideOfMissingTarget) {
  // The message names what exists.
  EXPECT_EQ(error_of(kScene, {"material.nope.density=1"}),
            "--set material.nope.density=1: no [[material]] named 'nope' (known: glass, steel)");
  EXPECT_EQ(error_of(kScene, {"particle.9.radius=1"}),
            "--set particle.9.radius=1: no [[particle]] with id 9 (ids: 3, 4, 5)");
  EXPECT_EQ(error_of(kScene, {"wall.2.rigid=true"}),
            "--set wall.2.rigid=true: no [[wall]] 2: the scene has 2 (indices 0 to 1)");
  EXPECT_EQ(error_of(kScene, {"simulation.dt"}), "--set simulation.dt: expected PATH=VALUE");
}

TEST(Scene, SyntaxError) {
  // toml++'s parse error, at its line and column (the second '=' on line 10).
  const std::string msg = error_of(edit(kScene, "density = 2500", "density = = 2500"), {});
  EXPECT_EQ(msg.rfind("s.toml:10:11: TOML syntax error: ", 0), 0u) << msg;
}

TEST(Scene, UnknownKey) {
  // Reported at the key, with the nearest known key.
  EXPECT_EQ(error_of(edit(kScene, "radius = 1e-3", "radus = 1e-3")),
            "s.toml:37:1: particle: unknown key 'radus' (did you mean 'radius'?)");
  // A prefix counts as a near miss.
  EXPECT_EQ(error_of(edit(kScene, "youngs_modulus = 2e11", "youngs = 2e11")),
            "s.toml:25:1: material: unknown key 'youngs' (did you mean 'youngs_modulus'?)");
  // Unknown top-level tables too (the key of "[simulaton]" is at column 2).
  EXPECT_EQ(error_of(edit(kScene, "[simulation]", "[simulaton]")),
            "s.toml:1:2: top level: unknown key 'simulaton' (did you mean 'simulation'?)");
  // No suggestion when nothing is close.
  EXPECT_EQ(error_of(edit(kScene, "every = 10", "colour = 10")),
            "s.toml:66:1: output.trace: unknown key 'colour'");
}

TEST(Scene, WrongType) {
  // The value's location and what it is.
  EXPECT_EQ(error_of(edit(kScene, "density = 2500", "density = \"2500\"")),
            "s.toml:10:11: material.density: expected a number > 0, got a string");
  // An element of a 3-vector, located at the element.
  EXPECT_EQ(error_of(edit(kScene, "gravity = [0, 0, -9]", "gravity = [0, \"y\", -9]")),
            "s.toml:4:15: simulation.gravity[1]: expected a number, got a string");
  // A 3-vector with two numbers.
  EXPECT_EQ(error_of(edit(kScene, "position = [0, 0, 0]", "position = [0, 0]")),
            "s.toml:38:12: particle.position: expected an array of 3 numbers, got 2 elements");
  // An integer key given a float.
  EXPECT_EQ(error_of(edit(kScene, "id = 4", "id = 4.5")),
            "s.toml:42:6: particle.id: expected an integer, got a float");
}

TEST(Scene, MissingRequiredValue) {
  // Reported at the table that lacks it ([[particle]] of id 3 starts on line 34).
  EXPECT_EQ(error_of(edit(kScene, "radius = 1e-3\n", "")),
            "s.toml:34:1: [[particle]]: missing required key 'radius'");
  EXPECT_EQ(error_of(edit(kScene, "dt = 1e-8\n", "")),
            "s.toml:1:1: [simulation]: missing required key 'dt'");
  // Neither modulus.
  EXPECT_EQ(error_of(edit(kScene, "youngs_modulus = 2e11\n", "")),
            "s.toml:22:1: [[material]]: missing required key 'youngs_modulus' (or "
            "'effective_modulus')");
}

TEST(Scene, UnknownMaterial) {
  // The name given and the names known.
  EXPECT_EQ(error_of(edit(kScene, "material = \"steel\"\nradius", "material = \"stel\"\nradius")),
            "s.toml:49:12: particle.material: unknown material 'stel' (known: glass, steel)");
  EXPECT_EQ(error_of(edit(kScene, "materials = [\"glass\", \"steel\"]",
                          "materials = [\"glass\", \"iron\"]")),
            "s.toml:30:23: pair.materials[1]: unknown material 'iron' (known: glass, steel)");
}

TEST(Scene, DuplicateParticleId) {
  // At the second id, naming the line of the first.
  EXPECT_EQ(error_of(edit(kScene, "id = 4", "id = 3")),
            "s.toml:42:6: particle.id: duplicate id 3 (first at line 35)");
}

TEST(Scene, DuplicateMaterialName) {
  EXPECT_EQ(error_of(edit(kScene, "name = \"steel\"", "name = \"glass\"")),
            "s.toml:23:8: material.name: duplicate material 'glass' (first at line 9)");
}

TEST(Scene, NegativeRadius) {
  EXPECT_EQ(error_of(edit(kScene, "radius = 1e-3", "radius = -1e-3")),
            "s.toml:37:10: particle.radius: expected a number > 0, got -0.001");
}

TEST(Scene, ZeroLengthWallNormal) {
  EXPECT_EQ(error_of(edit(kScene, "normal = [0, 0, 2]", "normal = [0, 0, 0]")),
            "s.toml:56:10: wall.normal: expected a nonzero vector, got [0, 0, 0]");
}

TEST(Scene, PoissonRatioOutOfRange) {
  // 0.5 is excluded: E = 2(1 - nu^2)E* and G* stay finite, but the material is incompressible.
  EXPECT_EQ(error_of(edit(kScene, "poisson_ratio = 0.3", "poisson_ratio = 0.5")),
            "s.toml:12:17: material.poisson_ratio: expected a number in (-1, 0.5), got 0.5");
}

TEST(Scene, ContactAngle90) {
  // 90 degrees: cos(theta) = 0, no pull; the range is [0, 90).
  EXPECT_EQ(error_of(edit(kScene, "contact_angle_deg = 20", "contact_angle_deg = 90")),
            "s.toml:18:21: material.contact_angle_deg: expected a number in [0, 90), got 90");
}

TEST(Scene, BothRestitutionAndDamping) {
  EXPECT_EQ(error_of(edit(kScene, "friction = 0.1\n", "damping_an = 1e-6\n")),
            "s.toml:15:14: material.damping_an: give either damping_an or restitution (with "
            "restitution_velocity), not both");
}

TEST(Scene, RestitutionWithoutParticlesNeedsRadius) {
  // No glass particle to take the reference radius from.
  const std::string text = edit(
      edit(kScene, "material = \"glass\"\nradius = 1e-3", "material = \"steel\"\nradius = 1e-3"),
      "material = \"glass\"\nradius = 1.5e-3", "material = \"steel\"\nradius = 1.5e-3");
  EXPECT_EQ(
      error_of(text).rfind("s.toml:13:15: material.restitution_radius: material 'glass' has no "
                           "particles",
                           0),
      0u)
      << error_of(text);
}

TEST(Scene, WallWithMaterialAndRigid) {
  EXPECT_EQ(error_of(edit(kScene, "rigid = true", "rigid = true\nmaterial = \"glass\"")),
            "s.toml:62:9: wall.rigid: give either material or rigid = true, not both");
}

TEST(Scene, TraceOfUnknownParticle) {
  EXPECT_EQ(error_of(edit(kScene, "particle = 5", "particle = 6")),
            "s.toml:65:12: output.trace.particle: unknown particle id 6 (ids: 3, 4, 5)");
}

TEST(Scene, PeriodicNeedsDomain) {
  EXPECT_EQ(error_of(edit(kScene, "seed = 7", "periodic = [true, false, false]")),
            "s.toml:6:12: simulation.periodic: a periodic axis needs a [domain] table with min and "
            "max");
}

TEST(Scene, DtAboveTimeStepLimit) {
  // The limit is that of the scene itself (dt does not enter it), named with its speed and the
  // default step; PHYSICS.md §4: t_c,min/10 is the largest, t_c,min/50 the default.
  const TimestepBound b = stability_bound(parse_scene(kScene, "s.toml"));
  ASSERT_GT(b.bound, 0.0);
  ASSERT_LT(b.limit, 1e-3);
  EXPECT_DOUBLE_EQ(b.bound, b.t_c_min / 50);
  EXPECT_DOUBLE_EQ(b.limit, b.t_c_min / 10);
  const std::string msg = error_of(edit(kScene, "dt = 1e-8", "dt = 1e-3"));
  const std::string head = fmt::format(
      "s.toml:2:6: simulation.dt: 0.001 s is above the time-step limit {:.3g} s (t_c,min/10 at "
      "{:.3g} m/s; the default is t_c,min/50 = {:.3g} s); use dt <= ",
      b.limit, b.speed, b.bound);
  ASSERT_EQ(msg.rfind(head, 0), 0u) << msg;
  // The suggested dt is accepted.
  const std::string suggested = msg.substr(head.size());
  EXPECT_LE(std::stod(suggested), b.limit);
  EXPECT_GT(std::stod(suggested), 0.99 * b.limit);  // and not needlessly small
  EXPECT_EQ(error_of(kScene, {"simulation.dt=" + suggested}), "(no error)");
}

TEST(Scene, StepsPerCollision) {
  // dt = t_c,min / N for N >= 10; the same scene given dt directly has the same step.
  const TimestepBound b = stability_bound(parse_scene(kScene, "s.toml"));
  const std::string no_dt = edit(kScene, "dt = 1e-8", "steps_per_collision = 20");
  EXPECT_DOUBLE_EQ(parse_scene(no_dt, "s.toml").dt, b.t_c_min / 20);
  EXPECT_DOUBLE_EQ(parse_scene(no_dt, "s.toml", {"simulation.steps_per_collision=10"}).dt, b.limit);
  EXPECT_EQ(error_of(no_dt, {"simulation.steps_per_collision=9.5"}),
            "--set simulation.steps_per_collision=9.5: simulation.steps_per_collision: expected a "
            "number >= 10, got 9.5");
  EXPECT_EQ(error_of(kScene, {"simulation.steps_per_collision=20"}),
            "--set simulation.steps_per_collision=20: simulation.steps_per_collision: give the time "
            "step as dt or as steps_per_collision, not both");
}

// Values that pass their own range but leave no time step: the bound is 0 (a radius of 1e-300 m)
// or the step count overflows (dt = 1e-300 s).
TEST(Scene, NoStableTimeStep) {
  EXPECT_EQ(error_of(kScene, {"particle.3.radius=1e-300"}),
            "s.toml:2:6: simulation.dt: no stable time step: the time-step limit is 0 s "
            "(t_c,min/10 at 0.502 m/s); a size, density, modulus or speed is out of range");
  EXPECT_EQ(error_of(kScene, {"simulation.dt=1e-300"}),
            "--set simulation.dt=1e-300: simulation.dt: expected at most 9e+15 steps, got 0.002 s "
            "/ 1e-300 s = 2e+297 steps");
}

TEST(Scene, SparseParticleIds) {
  // The engine maps ids through a table of (max - min + 1) slots.
  EXPECT_EQ(error_of(edit(kScene, "id = 5", "id = 5000")),
            "s.toml:48:6: particle.id: expected ids spread over at most 4 N + 1024 = 1036 values "
            "for N = 3 particles, got ids from 3 to 5000");
  EXPECT_EQ(error_of(edit(edit(kScene, "id = 5", "id = 9223372036854775807"), "id = 3",
                          "id = -9223372036854775808"),
                     {"output.trace.0.particle=4"}),
            "s.toml:48:6: particle.id: expected ids spread over at most 4 N + 1024 = 1036 values "
            "for N = 3 particles, got ids from -9223372036854775808 to 9223372036854775807");
  EXPECT_TRUE(ids_are_dense(-1, 1, 1));
  EXPECT_TRUE(ids_are_dense(10, 10 + 4 * 3 + 1024, 3));
  EXPECT_FALSE(ids_are_dense(10, 10 + 4 * 3 + 1025, 3));
}

// A generated cell: room for the bed between the walls, a bed at all, a size that can be built.
const std::string kCell = R"([simulation]
duration = 0.1

[[material]]
name = "beads"
density = 2000
effective_modulus = 5e6
poisson_ratio = 0.3
damping_an = 5e-6

[cell]
size_dp = [4, 6, 6]
fill_height_dp = 2
material = "beads"
)";

TEST(Scene, CellStepsPerCollision) {
  // A cell's phases: shear at t_c,min(v_shear)/N, deposition at t_c,min(free fall)/N, each on its
  // own; the defaults are t_c,min/50 of each phase.
  const Scene def = parse_scene(kCell, "s.toml");
  const Scene s = parse_scene(kCell, "s.toml",
                              {"simulation.steps_per_collision=10",
                               "cell.deposition.steps_per_collision=25"});
  EXPECT_DOUBLE_EQ(s.dt, 5 * def.dt);
  EXPECT_DOUBLE_EQ(s.cell->deposition_dt, 2 * def.cell->deposition_dt);
}

TEST(Scene, CellOutOfRange) {
  EXPECT_EQ(error_of(kCell), "(no error)");
  // Rough walls: a glued layer of diameter_max = 1.24/1.035 d_p on each side and a grain between
  // them, 4 x 1.198 = 4.79 d_p.
  EXPECT_EQ(error_of(kCell, {"cell.size_dp=[4, 4.7, 6]"}),
            "--set cell.size_dp=[4, 4.7, 6]: cell.size_dp[1]: expected a width of at least 4.79 "
            "d_p (room for a grain of diameter_max between the glued wall layers), got 4.7");
  EXPECT_EQ(error_of(kCell, {"cell.walls=flat", "cell.size_dp=[4, 2, 6]"}),
            "--set cell.size_dp=[4, 2, 6]: cell.size_dp[1]: expected a width of at least 2.4 d_p "
            "(room for a grain of diameter_max), got 2");
  EXPECT_EQ(error_of(edit(kCell, "fill_height_dp = 2", "fill_height_dp = 1e-6")),
            "s.toml:13:18: cell.fill_height_dp: expected a bed of at least one particle, got none "
            "at fill_height_dp = 1e-06 and packing_efficiency = 0.64");
  EXPECT_EQ(error_of(edit(kCell, "fill_height_dp = 2", "fill_height_dp = 7")),
            "s.toml:13:18: cell.fill_height_dp: expected a fill height <= the box height "
            "size_dp[2] = 6, got 7");
  EXPECT_EQ(error_of(kCell, {"cell.packing_efficiency=0.75"}),
            "--set cell.packing_efficiency=0.75: cell.packing_efficiency: expected a number in (0, "
            "0.74], got 0.75");
  // 1e6^3 d_p would take terabytes: refused before anything is generated.
  const std::string big = error_of(kCell, {"cell.size_dp=[1e6, 1e6, 1e6]"});
  EXPECT_EQ(big.rfind("--set cell.size_dp=[1e6, 1e6, 1e6]: cell.size_dp: expected a cell of at "
                      "most 1e+08 particles, got about ",
                      0),
            0u)
      << big;
  // The limit is the caller's: the estimate for this cell is about 40 particles.
  try {
    parse_scene(kCell, "s.toml", {}, SceneLimits{10});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("s.toml:12:11: cell.size_dp: expected a cell of at most "
                                          "10 particles, got about ",
                                          0),
              0u)
        << e.what();
  }
  const std::string image = error_of(kCell, {"cell.size_dp=[1, 6, 6]"});
  EXPECT_EQ(image.rfind("--set cell.size_dp=[1, 6, 6]: cell.size_dp[0]: expected a periodic length "
                        "along x of more than twice the interaction range, 2 (2 R_max + s_c + "
                        "skin) = ",
                        0),
            0u)
      << image;
  EXPECT_EQ(error_of(kCell, {"cell.v_shear=1e300"}),
            "s.toml:1:1: simulation.dt: no stable time step: the time-step limit is 0 s "
            "(t_c,min/10 at 1e+300 m/s); a size, density, modulus or speed is out of range");
  const std::string steps = error_of(kCell, {"cell.deposition.max_duration=1e300"});
  EXPECT_EQ(steps.rfind("--set cell.deposition.max_duration=1e300: cell.deposition.max_duration: "
                        "expected at most 9e+15 steps, got 1e+300 s / ",
                        0),
            0u)
      << steps;
}

// A cell's shear times given as the walls' relative displacement (configs/README.md): the walls
// move at -V/2 and +V/2, so after t they have moved V t against each other, and a displacement D
// is the shear time D / V (D in m) or D d_p / V (D in mean diameters). Every form resolves to
// seconds; at two speeds the same displacement gives times in the inverse ratio of the speeds.
const std::string kCellInDisplacements = kCell + R"(
[output.series]
every_dp = 0.5
[output.fields]
every_m = 2e-4
windows_dp = [[2, 4], [4, 8]]
[output.snapshots]
times_dp = [0, 6, 8]
)";

TEST(Scene, ShearGivenAsWallDisplacement) {
  const double d_p = 0.5 * (0.83e-3 + 1.24e-3);  // the cell's default diameters
  const std::string text =
      edit(kCellInDisplacements, "duration = 0.1", "shear_displacement_dp = 8");
  std::vector<Scene> at;
  for (const double v : {0.016, 0.16}) {
    at.push_back(
        parse_scene(text, "s.toml",
                    {fmt::format("cell.v_shear={}", v),
                     "simulation.stop_when_stationary={ window_dp = 4, tolerance = 0.01 }"}));
    const Scene& s = at.back();
    // The formulas, evaluated as the reader does (displacement in m, then over V): equal bits.
    EXPECT_EQ(s.duration, 8 * d_p / v) << v;
    EXPECT_EQ(s.stop_when_stationary->window, 4 * d_p / v) << v;
    EXPECT_EQ(s.stop_when_stationary->tolerance, 0.01) << v;
    EXPECT_EQ(s.series->every, 0.5 * d_p / v) << v;
    EXPECT_EQ(s.fields->every, 2e-4 / v) << v;
    ASSERT_EQ(s.fields->windows.size(), 2u);
    EXPECT_EQ(s.fields->windows[0][0], 2 * d_p / v) << v;
    EXPECT_EQ(s.fields->windows[1][1], s.duration) << v;  // the window ends with the shear
    ASSERT_EQ(s.snapshots->times.size(), 3u);
    EXPECT_EQ(s.snapshots->times[0], 0.0);
    EXPECT_EQ(s.snapshots->times[2], s.duration);
    // The displacement itself, V t, is the same 8 d_p at both speeds (to rounding).
    EXPECT_NEAR(s.duration * v, 8 * d_p, 1e-15 * 8 * d_p) << v;
    EXPECT_NEAR(s.snapshots->times[1] * v, 6 * d_p, 1e-15 * 6 * d_p) << v;
  }
  // Ten times the speed: a tenth of each time (to rounding).
  EXPECT_NEAR(at[0].duration / at[1].duration, 10.0, 1e-14);
  EXPECT_NEAR(at[0].fields->windows[0][1] / at[1].fields->windows[0][1], 10.0, 1e-14);
  EXPECT_NEAR(at[0].series->every / at[1].series->every, 10.0, 1e-14);
  EXPECT_NEAR(at[0].stop_when_stationary->window / at[1].stop_when_stationary->window, 10.0, 1e-14);
  // The same in m: 0.0016 m at 0.016 m/s is 0.1 s, the duration kCell gives in s.
  const Scene m = parse_scene(kCell, "s.toml", {"simulation.shear_displacement=0.0016"});
  EXPECT_EQ(m.duration, 0.1);
  EXPECT_EQ(m.duration, parse_scene(kCell, "s.toml").duration);
}

TEST(Scene, ShearDisplacementBadInput) {
  const std::string text =
      edit(kCellInDisplacements, "duration = 0.1", "shear_displacement_dp = 8");
  EXPECT_EQ(error_of(text), "(no error)");
  // One form of each shear time in a table (located at the second).
  EXPECT_EQ(error_of(edit(kCell, "duration = 0.1", "duration = 0.1\nshear_displacement_dp = 8")),
            "s.toml:3:25: simulation.shear_displacement_dp: give either duration or "
            "shear_displacement_dp, "
            "not both");
  EXPECT_EQ(error_of(edit(kCell, "duration = 0.1",
                          "shear_displacement = 0.1\nshear_displacement_dp = 8")),
            "s.toml:3:25: simulation.shear_displacement_dp: give either shear_displacement or "
            "shear_displacement_dp, not both");
  EXPECT_EQ(error_of(edit(text, "every_m = 2e-4", "every_m = 2e-4\nevery = 0.01")),
            "s.toml:20:9: output.fields.every: give either every_m or every, not both");
  EXPECT_EQ(error_of(edit(text, "windows_dp = [[2, 4], [4, 8]]",
                          "windows_dp = [[2, 4], [4, 8]]\nwindow = [0.01, 0.1]")),
            "s.toml:21:10: output.fields.window: give either windows_dp or window, not both");
  EXPECT_EQ(error_of(kCell, {"simulation.stop_when_stationary={ window = 1, window_m = 0.01 }"}),
            "--set simulation.stop_when_stationary={ window = 1, window_m = 0.01 }: "
            "simulation.stop_when_stationary.window_m: give either window or window_m, not both");
  // An override replaces the form the file gives (the file's duration, a study's base scene).
  EXPECT_EQ(error_of(kCell, {"simulation.shear_displacement_dp=8"}), "(no error)");
  EXPECT_EQ(error_of(text, {"output.fields.windows=[[0.01, 0.02]]", "output.fields.every=0.001",
                            "output.snapshots.times=[0.1]"}),
            "(no error)");
  // Without a cell there are no walls to move: refused, in the file and from --set.
  EXPECT_EQ(error_of(edit(kScene, "duration = 2e-3", "shear_displacement = 1e-3")),
            "s.toml:3:22: simulation.shear_displacement: needs a [cell]: a shear time given as a "
            "displacement is the time the cell's walls (at -V/2 and +V/2) take to move that far "
            "against each other");
  EXPECT_EQ(
      error_of(kScene, {"output.snapshots.times_dp=[1]"}),
      "--set output.snapshots.times_dp=[1]: output.snapshots.times_dp: needs a [cell]: a shear "
      "time given as a displacement is the time the cell's walls (at -V/2 and +V/2) take to "
      "move that far against each other");
  EXPECT_EQ(error_of(kScene, {"simulation.duration=1e-3"}), "(no error)");
  // Walls at rest never move any distance.
  EXPECT_EQ(error_of(kCell, {"cell.v_shear=0", "simulation.shear_displacement_dp=8"}),
            "--set simulation.shear_displacement_dp=8: simulation.shear_displacement_dp: a "
            "displacement needs cell.v_shear > 0 (the shear time is the walls' relative "
            "displacement / V), got 0");
  // Checked in s, shown as given.
  EXPECT_EQ(error_of(text, {"output.snapshots.times_dp=[9]"}),
            "--set output.snapshots.times_dp=[9]: output.snapshots.times_dp[0]: expected a time <= "
            "simulation.duration = 0.5175 s, got 9 d_p (0.582187 s)");
  EXPECT_EQ(
      error_of(text, {"output.fields.window_m=[0.004, 0.002]"}),
      "--set output.fields.window_m=[0.004, 0.002]: output.fields.window_m: expected t0 < t1 <= "
      "simulation.duration = 0.5175 s, got [0.004 m, 0.002 m] = [0.25, 0.125] s");
  EXPECT_EQ(error_of(text, {"output.series.every_dp=0"}),
            "--set output.series.every_dp=0: output.series.every_dp: expected a number > 0, got 0");
  // The missing duration names its forms in a cell.
  EXPECT_EQ(
      error_of(edit(kCell, "duration = 0.1\n", "")),
      "s.toml:1:1: [simulation]: missing required key 'duration' (or 'shear_displacement' in m or "
      "'shear_displacement_dp' in d_p)");
}

TEST(Scene, LoadScene) {
  // A file that cannot be read.
  EXPECT_THROW(
      {
        try {
          load_scene("/nonexistent/scene.toml");
        } catch (const InputError& e) {
          EXPECT_STREQ(e.what(), "/nonexistent/scene.toml: cannot read scene file");
          throw;
        }
      },
      InputError);
  // A file on disk: messages name its path.
  const std::string path = testing::TempDir() + "wetdem_test_scene.toml";
  std::ofstream(path) << edit(kScene, "radius = 1e-3", "radius = 0");
  try {
    load_scene(path);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              path + ":37:10: particle.radius: expected a number > 0, got 0");
  }
  std::ofstream(path) << kScene;
  EXPECT_EQ(load_scene(path, {"simulation.seed=11"}).seed, 11u);
  std::remove(path.c_str());
}

}  // namespace
}  // namespace wetdem
