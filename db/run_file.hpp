#pragma once
// The HDF5 run store: one file per run, written under a temporary name and renamed into place by
// commit(), so a crash, an interrupted run or a bad input never leaves a half-written run file.
//
// This is the store, not the layout: what `wetdem run` writes where, and how it is read back, is
// run/run_record.hpp (RunRecord), the one place the run file's groups are named. The readers
// below are generic (`wetdem export`, checkpoints, tests).
//
// Every file (run files and checkpoints, db/checkpoint.hpp) starts with a 512-byte HDF5 user
// block that HDF5 itself ignores and any HDF5 reader skips. commit() writes into it, after the
// HDF5 data, the checksum of the rest of the file:
//   "wetdem-file-checksum 1\nfnv1a64 <16 hex digits>\nbytes <file size>\n", zero padded
// so that a file truncated or damaged on disk after it was written is told from a good one
// (verify_run_file), which HDF5 alone does not do for raw data.
#include <concepts>
#include <cstdint>
#include <iosfwd>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace wetdem {

// A write that failed because of the storage, not of what was written: no space left, a quota,
// an I/O error (`error` is the errno). Once that is fixed the same write succeeds, so a run that
// stops on one can be resumed. what() names the file and says why ("No space left on device").
struct StorageError : std::runtime_error {
  StorageError(const std::string& what, int err) : std::runtime_error(what), error(err) {}
  int error;
};

class RunFile {
 public:
  // Opens `final_path + ".tmp"` for writing (truncating a leftover one). Throws
  // std::runtime_error naming the file when it cannot be created (StorageError when the storage
  // is at fault; so do the writes below).
  static RunFile create(const std::string& final_path);

  RunFile(RunFile&&) noexcept;
  RunFile& operator=(RunFile&&) noexcept;
  RunFile(const RunFile&) = delete;
  RunFile& operator=(const RunFile&) = delete;
  ~RunFile();  // without commit(): closes and removes the temporary file

  // A scalar variable-length UTF-8 string dataset; missing parent groups are created.
  void write_text(const std::string& path, const std::string& text);

  // An attribute on the group or dataset at `object_path` (a missing group is created); an
  // existing attribute of that name is replaced.
  void set_attribute(const std::string& object_path, const std::string& name,
                     const std::string& value);
  void set_attribute(const std::string& object_path, const std::string& name, double value);
  void set_attribute(const std::string& object_path, const std::string& name, std::int64_t value);
  void set_attribute(const std::string& object_path, const std::string& name, const char* value) {
    set_attribute(object_path, name, std::string(value));
  }
  template <std::integral T>
  requires(!std::same_as<T, bool> &&
           !std::same_as<T, std::int64_t>) void set_attribute(const std::string& object_path,
                                                              const std::string& name, T value) {
    set_attribute(object_path, name, static_cast<std::int64_t>(value));
  }

  // A 2-D double dataset of rows.size() / n_cols rows, row-major, with the attribute
  // `columns` = the names joined by commas (omitted when `columns` is empty).
  void write_table(const std::string& path, const std::vector<double>& rows, std::size_t n_cols,
                   const std::vector<std::string>& columns);

  // Flushes, closes, writes the checksum, syncs and renames the temporary file to the final path
  // (atomic; an existing file there is replaced). With `keep_previous`, an existing file at the
  // final path is first renamed to keep_previous (replacing what was there), so that the last
  // good file survives until the new one is in place: a crash between the two renames leaves
  // the final path empty and the previous file intact. No writes are possible afterwards.
  void commit(const std::string& keep_previous = {});

  const std::string& final_path() const;
  const std::string& tmp_path() const;
  bool committed() const;

 private:
  struct Impl;
  explicit RunFile(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Reading side. Errors (missing or unreadable file, missing dataset) throw std::runtime_error
// with a one-line message naming the file and the dataset.

// Checks a file written by RunFile against the checksum in its user block. Throws
// std::runtime_error with one line naming the file when it is missing, truncated, longer than
// written, not HDF5 or damaged (checksum mismatch). Returns false, without error, for an HDF5
// file written without a checksum (by a wetdem before them), true when it verifies.
bool verify_run_file(const std::string& file);

// All datasets of the file, as absolute paths ("/scene/text"), sorted.
std::vector<std::string> list_datasets(const std::string& file);

// Prints a dataset as CSV: a numeric 2-D dataset with a header row from its `columns` attribute
// (c0,c1,... without one), a 1-D or scalar one as one column named after the dataset, numbers as
// {:.17g} (integers as integers) so they round-trip; a string dataset as its text.
void export_csv(const std::string& file, const std::string& dataset, std::ostream& out);

// A numeric attribute of a group or dataset; throws naming file, object and attribute if absent.
double read_attribute(const std::string& file, const std::string& object, const std::string& name);

// The string attributes of a group or dataset by name (attributes of other types are left out);
// throws naming file and object if the object is absent.
std::map<std::string, std::string> read_string_attributes(const std::string& file,
                                                          const std::string& object);

// A scalar string dataset (write_text) as written.
std::string read_text(const std::string& file, const std::string& dataset);

// A 2-D double dataset as row-major values; n_cols receives its number of columns.
std::vector<double> read_table(const std::string& file, const std::string& dataset,
                               std::size_t& n_cols);

}  // namespace wetdem
