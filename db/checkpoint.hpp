#pragma once
// A checkpoint file: a StateArchive (engine/state.hpp) in HDF5, one dataset per entry.
//
// Layout:
//   /              attributes: format = "wetdem-checkpoint-1", the numbers of entries and of
//                  attributes, checksum (FNV-1a 64 of the entries' names and bytes, hex)
//   /state         string attributes given by the writer (scene, phase, time written, ...)
//   /state/<name>  an entry as an n x 1 double table; names with '/' become groups
// Doubles are stored as IEEE binary64 and read back bit for bit. The file is written under
// path + ".tmp" and renamed into place once complete (RunFile), so a crash while writing leaves
// the previous checkpoint intact; the checkpoint it replaces is kept as previous_checkpoint(path)
// (checkpoint.h5 -> checkpoint.prev.h5), so that one good checkpoint survives a damaged newest
// one. A checkpoint is verified whole (the file's checksum, db/run_file.hpp) and entry by entry.
#include <map>
#include <string>

#include "engine/state.hpp"

namespace wetdem {

// Throws std::invalid_argument for an entry name with an empty component ("a//b", "/a", "a/")
// and std::runtime_error naming the file when it cannot be written (StorageError when the
// storage is at fault: nothing is replaced then, the previous checkpoints stay as they were).
void write_checkpoint(const std::string& path, const StateArchive& ar,
                      const std::map<std::string, std::string>& attributes = {});

// Where write_checkpoint(path) keeps the checkpoint it replaces: "DIR/checkpoint.h5" ->
// "DIR/checkpoint.prev.h5".
std::string previous_checkpoint(const std::string& path);

// Throws std::runtime_error naming the file when it is missing, not HDF5, not a checkpoint,
// damaged (checksum mismatch) or unreadable.
StateArchive read_checkpoint(const std::string& path);
std::map<std::string, std::string> read_checkpoint_attributes(const std::string& path);

}  // namespace wetdem
