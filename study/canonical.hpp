#pragma once
// The canonical form of a resolved scene and the run id derived from it.
//
// canonical_scene() writes every physics- and output-relevant field of a Scene, after resolution
// (defaults filled in, A_n solved, the time steps resolved: t_c,min/50 by default), as
// "key = value" lines in a fixed order. Two scenes with the same canonical text run the same
// physics and write the same outputs, however their files were written (comments, key order,
// integers for floats, --set overrides, restitution instead of damping_an giving the same A_n).
//
// - Doubles are written with fmt "{}", the shortest text that reads back to the same double;
//   -0 is written as 0 (the same physics) and every NaN as nan; inf as inf / -inf.
// - Scene::file and Scene::text are provenance, not input: left out. So are the damping sources
//   (how A_n was given): the resolved A_n is what the engine uses.
// - A [cell] scene's particles and walls (glued grains, bed, wall planes) are generated from the
//   cell spec and its seed, which are written; the generated grains are not. Their last bits
//   depend on the build (with -march=native the generator's arithmetic is contracted into FMAs and
//   the bed differs in the last place from a generic build's), so listing or digesting them would
//   make a cell's id depend on the compiler and CPU rather than on the input. Explicit
//   [[particle]] and [[wall]] tables are input and are listed. The engine version and git commit
//   are provenance, recorded by the run, not part of the id.
// - The thread count is not part of a scene: results are deterministic for a fixed thread count,
//   which the run records as provenance.
//
// kCanonicalVersion is the first line; a deliberate change of the form must increase it (and
// changes every id). A key added later whose line is written only when it differs from the
// behaviour before it (cell.deposition.dry = true) extends the form without changing old ids.
#include <cstdint>
#include <string>
#include <string_view>

#include "engine/scene.hpp"

namespace wetdem {

inline constexpr int kCanonicalVersion = 2;  // 2: deposition until rms speed and height drift

std::string canonical_scene(const Scene& scene);

// A TOML basic string: the text in double quotes, with quotes, backslashes and control
// characters escaped (the form canonical_scene() writes strings in; study files quote keys with it).
std::string toml_quoted(std::string_view s);

// 64-bit FNV-1a of the bytes.
std::uint64_t fnv1a64(std::string_view bytes);

// The run id: FNV-1a (64 bit) of canonical_scene(scene) as 16 lowercase hex digits. An identity,
// not a security property: FNV is not collision resistant against a deliberate attempt (no
// cryptographic library is among the dependencies). Accidental collisions are ~n²/2^65.
std::string run_id(const Scene& scene);

}  // namespace wetdem
