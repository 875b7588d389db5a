#include "db/run_file.hpp"

#include <H5Cpp.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <utility>

namespace fs = std::filesystem;

namespace wetdem {
namespace {

// The errno behind the last failed HDF5 call, when its error stack carries one: the sec2
// driver's "file write failed: ..., errno = 28, error message = 'No space left on device'" is deep
// in the stack, below the C++ API's message ("H5Dwrite failed"), and the stack is cleared by the
// next HDF5 call (the destructors run while the exception unwinds), so it is read as it fails.
int g_h5_errno = 0;

herr_t note_errno(unsigned, const H5E_error2_t* e, void*) {
  if (g_h5_errno == 0 && e && e->desc)
    if (const char* p = std::strstr(e->desc, "errno = ")) g_h5_errno = std::atoi(p + 8);
  return 0;
}

// HDF5 prints its error stack to stderr by default; every message here goes through exceptions,
// and this handler only notes the errno.
herr_t on_h5_error(hid_t stack, void*) {
  H5Ewalk2(stack, H5E_WALK_UPWARD, note_errno, nullptr);  // innermost first
  return 0;
}

void quiet_hdf5() {
  static const bool once = [] {
    H5Eset_auto2(H5E_DEFAULT, on_h5_error, nullptr);
    return true;
  }();
  (void)once;
}

// Failures that are the storage's, not the data's: the same write succeeds once they are fixed.
bool storage_errno(int err) { return err == ENOSPC || err == EDQUOT || err == EIO || err == EFBIG; }

// "FILE: WHAT: strerror", a StorageError when the storage is at fault.
[[noreturn]] void throw_errno(const std::string& file, const std::string& what, int err) {
  const std::string m = fmt::format("{}: {}: {}", file, what, std::strerror(err));
  if (storage_errno(err)) throw StorageError(m, err);
  throw std::runtime_error(m);
}

constexpr std::size_t kUserBlock = 512;  // HDF5: a power of two >= 512
constexpr const char* kChecksumMagic = "wetdem-file-checksum 1\n";
constexpr unsigned char kHdf5Signature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};

constexpr off_t kReserve = 64 * 1024;

// The file is to be removed: its closing flush must not fail. On a full disk it would, and HDF5
// 1.10 would then keep the file open and loop over it when the library closes at exit. Its
// descriptor (the sec2 driver's) is pointed at an anonymous memory file instead, which takes the
// last metadata writes; the real file is removed by name afterwards.
void discard_writes(hid_t file) {
  void* handle = nullptr;
  if (H5Fget_vfd_handle(file, H5P_DEFAULT, &handle) < 0 || handle == nullptr) return;
  const int sink = ::memfd_create("wetdem-discarded-file", MFD_CLOEXEC);
  if (sink < 0) return;
  ::dup2(sink, *static_cast<int*>(handle));
  ::close(sink);
}

// A file-size limit (ulimit -f, EFBIG) refuses the memory file's writes as well: lifted to its
// hard limit while a discarded file closes.
class FileSizeLimitLifted {
 public:
  FileSizeLimitLifted() {
    if (::getrlimit(RLIMIT_FSIZE, &old_) == 0 && old_.rlim_cur != old_.rlim_max) {
      rlimit lifted = old_;
      lifted.rlim_cur = old_.rlim_max;
      changed_ = ::setrlimit(RLIMIT_FSIZE, &lifted) == 0;
    }
  }
  ~FileSizeLimitLifted() {
    if (changed_) ::setrlimit(RLIMIT_FSIZE, &old_);
  }
  FileSizeLimitLifted(const FileSizeLimitLifted&) = delete;
  FileSizeLimitLifted& operator=(const FileSizeLimitLifted&) = delete;

 private:
  rlimit old_{};
  bool changed_ = false;
};

// FNV-1a 64 of the bytes of `fd` from `offset` to `end` (the same hash as run ids and checkpoint
// entries: no further dependency for a checksum that guards against accidents, not attacks).
std::uint64_t hash_file(int fd, const std::string& file, off_t offset, off_t end) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  std::vector<unsigned char> buf(1 << 20);
  while (offset < end) {
    const auto want = static_cast<std::size_t>(std::min<off_t>(end - offset, static_cast<off_t>(buf.size())));
    const ssize_t n = ::pread(fd, buf.data(), want, offset);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw_errno(file, "read", errno);
    if (n == 0) break;  // shorter than it was a moment ago
    for (ssize_t k = 0; k < n; ++k) h = (h ^ buf[static_cast<std::size_t>(k)]) * 0x100000001b3ULL;
    offset += n;
  }
  return h;
}

// Writes the user block's checksum header into the closed HDF5 file and syncs it to disk.
void write_checksum(const std::string& file) {
  const int fd = ::open(file.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) throw_errno(file, "cannot open to write its checksum", errno);
  try {
    struct stat st {};
    if (::fstat(fd, &st) != 0) throw_errno(file, "fstat", errno);
    const std::uint64_t h = hash_file(fd, file, static_cast<off_t>(kUserBlock), st.st_size);
    std::string head = fmt::format("{}fnv1a64 {:016x}\nbytes {}\n", kChecksumMagic, h,
                                   static_cast<long long>(st.st_size));
    head.resize(kUserBlock, '\0');
    if (::pwrite(fd, head.data(), head.size(), 0) != static_cast<ssize_t>(head.size()))
      throw_errno(file, "writing its checksum", errno ? errno : EIO);
    // The data must be on disk before the rename makes it visible under the final name.
    if (::fsync(fd) != 0) throw_errno(file, "fsync", errno);
  } catch (...) {
    ::close(fd);
    throw;
  }
  if (::close(fd) != 0) throw_errno(file, "close", errno);  // NFS reports some errors only here
}

// File locking where the filesystem supports it; where it does not (NFS, Lustre on many clusters)
// HDF5 1.10 would refuse to open the file at all.
H5::FileAccPropList access_props() {
  H5::FileAccPropList fapl;
#if H5_VERSION_GE(1, 10, 7)
  H5Pset_file_locking(fapl.getId(), true, true);
#endif
  return fapl;
}

std::string h5_message(const H5::Exception& e) {
  std::string m = e.getDetailMsg();
  return m.empty() ? std::string("HDF5 error") : m;
}

// "/a//b/" -> "/a/b"; "a/b" -> "/a/b"; "" and "/" -> "/".
std::string normalize(const std::string& path) {
  std::string out = "/";
  std::size_t i = 0;
  while (i < path.size()) {
    while (i < path.size() && path[i] == '/') ++i;
    std::size_t j = i;
    while (j < path.size() && path[j] != '/') ++j;
    if (j > i) {
      if (out.size() > 1) out += '/';
      out.append(path, i, j - i);
    }
    i = j;
  }
  return out;
}

std::vector<std::string> prefixes(const std::string& norm) {  // "/a/b" -> {"/a", "/a/b"}
  std::vector<std::string> out;
  for (std::size_t i = 1; i <= norm.size(); ++i)
    if (i == norm.size() || norm[i] == '/') out.push_back(norm.substr(0, i));
  if (norm == "/") out.clear();
  return out;
}

std::string parent_of(const std::string& norm) {
  auto k = norm.rfind('/');
  return k == 0 || k == std::string::npos ? std::string("/") : norm.substr(0, k);
}

std::string leaf_of(const std::string& norm) { return norm.substr(norm.rfind('/') + 1); }

// Whether every link on the path exists (H5Lexists needs the parents to exist).
bool path_exists(hid_t loc, const std::string& norm) {
  if (norm == "/") return true;
  for (const auto& p : prefixes(norm))
    if (H5Lexists(loc, p.c_str(), H5P_DEFAULT) <= 0) return false;
  return true;
}

H5::StrType vlen_utf8() {
  H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
  t.setCset(H5T_CSET_UTF8);
  return t;
}

std::string join(const std::vector<std::string>& parts, char sep) {
  std::string out;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (i) out += sep;
    out += parts[i];
  }
  return out;
}

}  // namespace

struct RunFile::Impl {
  std::string final_path, tmp_path;
  std::unique_ptr<H5::H5File> h5;  // set while open
  bool open = false;
  bool committed = false;

  void require_open(const char* what) const {
    if (!open) throw std::logic_error(fmt::format("{}: {} after commit()", final_path, what));
  }

  // Creates the group at `norm` and its parents; throws if a component is a dataset.
  void ensure_group(const std::string& norm) {
    for (const auto& p : prefixes(norm)) {
      if (H5Lexists(h5->getId(), p.c_str(), H5P_DEFAULT) > 0) {
        if (h5->childObjType(p) != H5O_TYPE_GROUP)
          throw std::runtime_error(fmt::format("{}: {} exists and is not a group", tmp_path, p));
      } else {
        h5->createGroup(p).close();
      }
    }
  }

  // A fresh link at `norm`: parents created, an existing object of that name unlinked.
  void prepare_leaf(const std::string& norm) {
    if (norm == "/") throw std::invalid_argument("RunFile: a dataset path must not be \"/\"");
    ensure_group(parent_of(norm));
    if (H5Lexists(h5->getId(), norm.c_str(), H5P_DEFAULT) > 0) h5->unlink(norm);
  }

  template <class F>
  void with_object(const std::string& object_path, F&& fn) {
    const std::string norm = normalize(object_path);
    // Objects are closed explicitly: a failing close (a flush on a full disk) then throws, where
    // the C++ API's destructors would only print it and carry on.
    if (norm == "/") {
      H5::Group g = h5->openGroup("/");
      fn(static_cast<H5::H5Object&>(g));
      g.close();
      return;
    }
    if (!path_exists(h5->getId(), norm)) ensure_group(norm);
    if (h5->childObjType(norm) == H5O_TYPE_DATASET) {
      H5::DataSet d = h5->openDataSet(norm);
      fn(static_cast<H5::H5Object&>(d));
      d.close();
    } else {
      H5::Group g = h5->openGroup(norm);
      fn(static_cast<H5::H5Object&>(g));
      g.close();
    }
  }

  template <class F>
  void guarded(const std::string& what, F&& fn) {
    require_open(what.c_str());
    g_h5_errno = 0;
    try {
      fn();
    } catch (const H5::Exception& e) {
      if (storage_errno(g_h5_errno)) throw_errno(tmp_path, what, g_h5_errno);
      throw std::runtime_error(fmt::format("{}: {}: {}", tmp_path, what, h5_message(e)));
    }
  }

  void set_attr(const std::string& object_path, const std::string& name,
                const H5::DataType& file_type, const H5::DataType& mem_type, const void* value,
                const std::string* text) {
    guarded(fmt::format("attribute {}@{}", normalize(object_path), name), [&] {
      with_object(object_path, [&](H5::H5Object& obj) {
        if (obj.attrExists(name)) obj.removeAttr(name);
        H5::Attribute a = obj.createAttribute(name, file_type, H5::DataSpace(H5S_SCALAR));
        if (text)
          a.write(mem_type, *text);
        else
          a.write(mem_type, value);
        a.close();
      });
    });
  }
};

RunFile::RunFile(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
RunFile::RunFile(RunFile&&) noexcept = default;
RunFile& RunFile::operator=(RunFile&& o) noexcept {
  if (this != &o) {
    RunFile dying(std::move(*this));  // removes our own uncommitted temporary
    impl_ = std::move(o.impl_);
  }
  return *this;
}

RunFile::~RunFile() {
  if (!impl_ || impl_->committed) return;
  if (impl_->open) {
    const FileSizeLimitLifted lifted;
    discard_writes(impl_->h5->getId());
    try {
      impl_->h5->close();
    } catch (...) {
      // Not expected (the writes go to memory). HDF5 1.10 crashes when a file whose close
      // failed is closed again (by ~H5File): the object is let go instead.
      (void)impl_->h5.release();
    }
  }
  std::error_code ec;
  fs::remove(impl_->tmp_path, ec);
}

RunFile RunFile::create(const std::string& final_path) {
  quiet_hdf5();
  auto impl = std::make_unique<Impl>();
  impl->final_path = final_path;
  impl->tmp_path = final_path + ".tmp";
  // Probe with plain stdio first: HDF5's own message would not say why (no directory, no
  // permission).
  const int probe = ::open(impl->tmp_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (probe < 0) throw_errno(impl->tmp_path, "cannot create file", errno);
  // Room for the superblock and the first metadata, reserved here because HDF5 1.10, when its
  // H5Fcreate cannot write them, keeps a half-made file that it cannot close ("infinite loop
  // closing library" at exit). H5F_ACC_TRUNC below releases the reservation at once.
  const int reserved = ::posix_fallocate(probe, 0, kReserve);
  ::close(probe);
  if (storage_errno(reserved)) {
    std::error_code ec;
    fs::remove(impl->tmp_path, ec);
    throw_errno(impl->tmp_path, "cannot create file", reserved);
  }
  g_h5_errno = 0;
  try {
    H5::FileCreatPropList fcpl;
    fcpl.setUserblock(kUserBlock);  // the checksum's place, written by commit()
    impl->h5 = std::make_unique<H5::H5File>(impl->tmp_path, H5F_ACC_TRUNC, fcpl, access_props());
  } catch (const H5::Exception& e) {
    std::error_code ec;
    fs::remove(impl->tmp_path, ec);
    if (storage_errno(g_h5_errno)) throw_errno(impl->tmp_path, "cannot create HDF5 file", g_h5_errno);
    throw std::runtime_error(
        fmt::format("{}: cannot create HDF5 file: {}", impl->tmp_path, h5_message(e)));
  }
  impl->open = true;
  return RunFile(std::move(impl));
}

const std::string& RunFile::final_path() const { return impl_->final_path; }
const std::string& RunFile::tmp_path() const { return impl_->tmp_path; }
bool RunFile::committed() const { return impl_->committed; }

void RunFile::write_text(const std::string& path, const std::string& text) {
  const std::string norm = normalize(path);
  impl_->guarded("dataset " + norm, [&] {
    impl_->prepare_leaf(norm);
    const H5::StrType t = vlen_utf8();
    H5::DataSet ds = impl_->h5->createDataSet(norm, t, H5::DataSpace(H5S_SCALAR));
    ds.write(text, t);
    ds.close();
  });
}

void RunFile::set_attribute(const std::string& object_path, const std::string& name,
                            const std::string& value) {
  const H5::StrType t = vlen_utf8();
  impl_->set_attr(object_path, name, t, t, nullptr, &value);
}

void RunFile::set_attribute(const std::string& object_path, const std::string& name, double value) {
  impl_->set_attr(object_path, name, H5::PredType::IEEE_F64LE, H5::PredType::NATIVE_DOUBLE, &value,
                  nullptr);
}

void RunFile::set_attribute(const std::string& object_path, const std::string& name,
                            std::int64_t value) {
  impl_->set_attr(object_path, name, H5::PredType::STD_I64LE, H5::PredType::NATIVE_INT64, &value,
                  nullptr);
}

void RunFile::write_table(const std::string& path, const std::vector<double>& rows,
                          std::size_t n_cols, const std::vector<std::string>& columns) {
  const std::string norm = normalize(path);
  if (n_cols == 0) throw std::invalid_argument(fmt::format("write_table {}: n_cols is 0", norm));
  if (rows.size() % n_cols != 0)
    throw std::invalid_argument(
        fmt::format("write_table {}: {} values are not rows of {}", norm, rows.size(), n_cols));
  if (!columns.empty() && columns.size() != n_cols)
    throw std::invalid_argument(fmt::format("write_table {}: {} column names for {} columns", norm,
                                            columns.size(), n_cols));
  for (const auto& c : columns)
    if (c.find(',') != std::string::npos)
      throw std::invalid_argument(
          fmt::format("write_table {}: column name '{}' contains a comma", norm, c));

  const hsize_t n_rows = rows.size() / n_cols;
  impl_->guarded("dataset " + norm, [&] {
    impl_->prepare_leaf(norm);
    const hsize_t dims[2] = {n_rows, n_cols};
    H5::DataSpace space(2, dims);
    H5::DSetCreatPropList props;
    // Long traces compress well (smooth columns); small tables stay contiguous.
    if (rows.size() >= 4096) {
      const hsize_t chunk_rows = std::clamp<hsize_t>(65536 / n_cols, 1, n_rows);
      const hsize_t chunk[2] = {chunk_rows, n_cols};
      props.setChunk(2, chunk);
      if (H5Zfilter_avail(H5Z_FILTER_SHUFFLE) > 0) props.setShuffle();
      if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) props.setDeflate(4);
    }
    // No chunk cache: each chunk is written by write() itself, so that a write the storage
    // refuses fails there and leaves no dirty chunk behind (HDF5 1.10 cannot then close the
    // dataset, nor the file, and crashes trying).
    H5::DSetAccPropList access;
    access.setChunkCache(0, 0, 1.0);
    H5::DataSet ds = impl_->h5->createDataSet(norm, H5::PredType::IEEE_F64LE, space, props, access);
    if (!rows.empty()) ds.write(rows.data(), H5::PredType::NATIVE_DOUBLE);
    if (!columns.empty()) {
      const H5::StrType t = vlen_utf8();
      H5::Attribute a = ds.createAttribute("columns", t, H5::DataSpace(H5S_SCALAR));
      a.write(t, join(columns, ','));
      a.close();
    }
    // The chunk cache is written out here: a full disk shows as a failing close, which the
    // destructor would only print (the file would then hold zeros where the data should be).
    ds.close();
  });
}

void RunFile::commit(const std::string& keep_previous) {
  Impl& m = *impl_;
  m.guarded("commit", [&] {
    m.h5->flush(H5F_SCOPE_GLOBAL);  // on failure the destructor closes it, into the memory file
    try {
      m.h5->close();
    } catch (...) {
      (void)m.h5.release();  // never closed twice (see ~RunFile)
      m.open = false;
      throw;
    }
  });
  m.open = false;
  write_checksum(m.tmp_path);  // and fsync: on disk before the rename makes it visible
  std::error_code ec;
  if (!keep_previous.empty() && fs::exists(m.final_path, ec)) {
    fs::rename(m.final_path, keep_previous, ec);
    if (ec)
      throw_errno(m.final_path, fmt::format("cannot rename it to {}", keep_previous), ec.value());
  }
  fs::rename(m.tmp_path, m.final_path, ec);
  if (ec)
    throw std::runtime_error(
        fmt::format("cannot rename {} to {}: {}", m.tmp_path, m.final_path, ec.message()));
  m.committed = true;
  fs::path dir = fs::path(m.final_path).parent_path();
  if (dir.empty()) dir = ".";
  if (int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY); fd >= 0) {
    ::fsync(fd);  // best effort: the rename itself is already atomic
    ::close(fd);
  }
}

// ---------------------------------------------------------------------------------------------
// Reading

namespace {

H5::H5File open_for_reading(const std::string& file) {
  quiet_hdf5();
  std::error_code ec;
  if (!fs::exists(file, ec)) throw std::runtime_error(fmt::format("{}: no such file", file));
  if (fs::is_directory(file, ec))
    throw std::runtime_error(fmt::format("{}: is a directory, not an HDF5 file", file));
  try {
    if (!H5::H5File::isHdf5(file))
      throw std::runtime_error(fmt::format("{}: not an HDF5 file", file));
    return H5::H5File(file, H5F_ACC_RDONLY, H5::FileCreatPropList::DEFAULT, access_props());
  } catch (const H5::Exception& e) {
    throw std::runtime_error(fmt::format("{}: cannot open: {}", file, h5_message(e)));
  }
}

}  // namespace

bool verify_run_file(const std::string& file) {
  quiet_hdf5();
  std::error_code ec;
  if (!fs::exists(file, ec)) throw std::runtime_error(fmt::format("{}: no such file", file));
  if (fs::is_directory(file, ec))
    throw std::runtime_error(fmt::format("{}: is a directory, not a run file", file));
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw std::runtime_error(fmt::format("{}: cannot open: {}", file, std::strerror(errno)));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw std::runtime_error(fmt::format("{}: fstat: {}", file, std::strerror(errno)));
  if (st.st_size == 0) throw std::runtime_error(fmt::format("{}: empty (0 bytes): truncated", file));
  char head[kUserBlock] = {};
  const ssize_t n = ::pread(fd, head, sizeof head, 0);
  if (n < 0) throw std::runtime_error(fmt::format("{}: read: {}", file, std::strerror(errno)));
  if (n >= 8 && std::memcmp(head, kHdf5Signature, 8) == 0) {
    // Written before run files carried a checksum: HDF5's own checks (superblock, end of file)
    // are all there is.
    H5::H5File f = open_for_reading(file);
    return false;
  }
  const std::size_t magic = std::strlen(kChecksumMagic);
  unsigned long long expected_size = 0;
  char hex[17] = {};
  if (static_cast<std::size_t>(n) < magic || std::memcmp(head, kChecksumMagic, magic) != 0 ||
      std::sscanf(head + magic, "fnv1a64 %16[0-9a-f]\nbytes %llu\n", hex, &expected_size) != 2) {
    // A checksummed file whose header is gone, or no run file at all.
    try {
      if (H5::H5File::isHdf5(file))
        throw std::runtime_error(fmt::format("{}: damaged: its checksum header is unreadable", file));
    } catch (const H5::Exception&) {
    }
    throw std::runtime_error(fmt::format("{}: not an HDF5 file (nor a wetdem checksum header)", file));
  }
  const auto size = static_cast<unsigned long long>(st.st_size);
  if (size < expected_size)
    throw std::runtime_error(fmt::format("{}: truncated: {} of the {} bytes written", file, size, expected_size));
  if (size > expected_size)
    throw std::runtime_error(fmt::format("{}: damaged: {} bytes, {} written", file, size, expected_size));
  const std::uint64_t h = hash_file(fd, file, static_cast<off_t>(kUserBlock), st.st_size);
  if (fmt::format("{:016x}", h) != hex)
    throw std::runtime_error(fmt::format(
        "{}: damaged: its bytes do not match the checksum written with them (fnv1a64 {:016x}, "
        "written {})", file, h, hex));
  return true;
}

namespace {

herr_t collect_dataset(hid_t, const char* name, const H5O_info_t* info, void* data) {
  if (info->type == H5O_TYPE_DATASET)
    static_cast<std::vector<std::string>*>(data)->push_back(normalize(name));
  return 0;
}

class CsvWriter {
 public:
  explicit CsvWriter(std::ostream& out) : out_(out) {}
  ~CsvWriter() { flush(); }
  fmt::memory_buffer& buf() { return buf_; }
  void end_line() {
    buf_.push_back('\n');
    if (buf_.size() > (1u << 20)) flush();
  }
  void flush() {
    out_.write(buf_.data(), static_cast<std::streamsize>(buf_.size()));
    buf_.clear();
  }

 private:
  std::ostream& out_;
  fmt::memory_buffer buf_;
};

void export_strings(H5::DataSet& ds, CsvWriter& w) {
  H5::StrType ft = ds.getStrType();
  H5::DataSpace space = ds.getSpace();
  const hssize_t n = space.getSimpleExtentNpoints();
  std::vector<std::string> items;
  if (space.getSimpleExtentNdims() == 0) {
    std::string s;
    ds.read(s, ft, space, space);
    items.push_back(std::move(s));
  } else if (ft.isVariableStr()) {
    std::vector<char*> ptrs(static_cast<std::size_t>(n), nullptr);
    H5::StrType mt(H5::PredType::C_S1, H5T_VARIABLE);
    mt.setCset(ft.getCset());
    ds.read(ptrs.data(), mt);
    for (char* p : ptrs) items.emplace_back(p ? p : "");
    H5Dvlen_reclaim(mt.getId(), space.getId(), H5P_DEFAULT, ptrs.data());
  } else {
    const std::size_t len = ft.getSize();
    std::vector<char> raw(len * static_cast<std::size_t>(n));
    ds.read(raw.data(), ft);
    for (hssize_t i = 0; i < n; ++i) {
      const char* p = raw.data() + static_cast<std::size_t>(i) * len;
      items.emplace_back(p, strnlen(p, len));
    }
  }
  for (const auto& s : items) {
    fmt::format_to(std::back_inserter(w.buf()), "{}", s);
    if (s.empty() || s.back() != '\n') w.end_line();
  }
}

std::string columns_attribute(H5::DataSet& ds) {
  if (!ds.attrExists("columns")) return {};
  H5::Attribute a = ds.openAttribute("columns");
  if (a.getTypeClass() != H5T_STRING) return {};
  std::string s;
  a.read(a.getStrType(), s);
  return s;
}

template <class T>
void export_numbers(H5::DataSet& ds, const H5::PredType& mem_type, const std::string& name,
                    CsvWriter& w) {
  H5::DataSpace space = ds.getSpace();
  const int rank = space.getSimpleExtentNdims();
  if (rank > 2)
    throw std::runtime_error(fmt::format("rank {} datasets cannot be printed as CSV", rank));
  hsize_t dims[2] = {1, 1};
  if (rank > 0) space.getSimpleExtentDims(dims);
  const hsize_t n_rows = dims[0], n_cols = rank == 2 ? dims[1] : 1;

  std::string header = columns_attribute(ds);
  if (header.empty()) {
    if (rank == 2) {
      for (hsize_t c = 0; c < n_cols; ++c) header += fmt::format("{}c{}", c ? "," : "", c);
    } else {
      header = name;
    }
  }
  fmt::format_to(std::back_inserter(w.buf()), "{}", header);
  w.end_line();
  if (n_rows == 0 || n_cols == 0) return;

  const hsize_t block = std::max<hsize_t>(1, 65536 / n_cols);
  std::vector<T> values;
  for (hsize_t r0 = 0; r0 < n_rows; r0 += block) {
    const hsize_t nr = std::min(block, n_rows - r0);
    values.resize(static_cast<std::size_t>(nr * n_cols));
    if (rank == 0) {
      ds.read(values.data(), mem_type);
    } else {
      const hsize_t start[2] = {r0, 0}, count[2] = {nr, n_cols};
      H5::DataSpace file_space = ds.getSpace();
      file_space.selectHyperslab(H5S_SELECT_SET, count, start);
      H5::DataSpace mem_space(rank, count);
      ds.read(values.data(), mem_type, mem_space, file_space);
    }
    auto it = std::back_inserter(w.buf());
    for (hsize_t r = 0; r < nr; ++r) {
      for (hsize_t c = 0; c < n_cols; ++c) {
        if (c) w.buf().push_back(',');
        if constexpr (std::is_floating_point_v<T>)
          fmt::format_to(it, "{:.17g}", values[r * n_cols + c]);
        else
          fmt::format_to(it, "{}", values[r * n_cols + c]);
      }
      w.end_line();
    }
  }
}

}  // namespace

std::vector<std::string> list_datasets(const std::string& file) {
  H5::H5File f = open_for_reading(file);
  std::vector<std::string> out;
  if (H5Ovisit(f.getId(), H5_INDEX_NAME, H5_ITER_INC, collect_dataset, &out) < 0)
    throw std::runtime_error(fmt::format("{}: cannot list the datasets", file));
  std::sort(out.begin(), out.end());
  return out;
}

void export_csv(const std::string& file, const std::string& dataset, std::ostream& out) {
  H5::H5File f = open_for_reading(file);
  const std::string norm = normalize(dataset);
  try {
    if (!path_exists(f.getId(), norm))
      throw std::runtime_error(fmt::format("{}: no dataset {}", file, norm));
    if (norm == "/" || f.childObjType(norm) != H5O_TYPE_DATASET)
      throw std::runtime_error(fmt::format("{}: {} is a group, not a dataset", file, norm));
    H5::DataSet ds = f.openDataSet(norm);
    CsvWriter w(out);
    switch (ds.getTypeClass()) {
      case H5T_STRING:
        export_strings(ds, w);
        break;
      case H5T_FLOAT:
        export_numbers<double>(ds, H5::PredType::NATIVE_DOUBLE, leaf_of(norm), w);
        break;
      case H5T_INTEGER:
        if (ds.getIntType().getSign() == H5T_SGN_NONE)
          export_numbers<std::uint64_t>(ds, H5::PredType::NATIVE_UINT64, leaf_of(norm), w);
        else
          export_numbers<std::int64_t>(ds, H5::PredType::NATIVE_INT64, leaf_of(norm), w);
        break;
      default:
        throw std::runtime_error("its data type cannot be printed as CSV");
    }
  } catch (const H5::Exception& e) {
    throw std::runtime_error(fmt::format("{}: {}: {}", file, norm, h5_message(e)));
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    if (what.rfind(file + ":", 0) == 0) throw;
    throw std::runtime_error(fmt::format("{}: {}: {}", file, norm, what));
  }
}

std::vector<double> read_table(const std::string& file, const std::string& dataset,
                               std::size_t& n_cols) {
  H5::H5File f = open_for_reading(file);
  const std::string norm = normalize(dataset);
  try {
    if (!path_exists(f.getId(), norm))
      throw std::runtime_error(fmt::format("{}: no dataset {}", file, norm));
    H5::DataSet ds = f.openDataSet(norm);
    H5::DataSpace space = ds.getSpace();
    if (space.getSimpleExtentNdims() != 2)
      throw std::runtime_error(fmt::format("{}: {} is not a table", file, norm));
    hsize_t dims[2];
    space.getSimpleExtentDims(dims);
    n_cols = static_cast<std::size_t>(dims[1]);
    std::vector<double> rows(static_cast<std::size_t>(dims[0] * dims[1]));
    if (!rows.empty()) ds.read(rows.data(), H5::PredType::NATIVE_DOUBLE);
    return rows;
  } catch (const H5::Exception& e) {
    throw std::runtime_error(fmt::format("{}: {}: {}", file, norm, h5_message(e)));
  }
}

std::string read_text(const std::string& file, const std::string& dataset) {
  H5::H5File f = open_for_reading(file);
  const std::string norm = normalize(dataset);
  try {
    if (!path_exists(f.getId(), norm))
      throw std::runtime_error(fmt::format("{}: no dataset {}", file, norm));
    H5::DataSet ds = f.openDataSet(norm);
    if (ds.getTypeClass() != H5T_STRING || ds.getSpace().getSimpleExtentNdims() != 0)
      throw std::runtime_error(fmt::format("{}: {} is not a text", file, norm));
    std::string s;
    ds.read(s, ds.getStrType(), ds.getSpace(), ds.getSpace());
    return s;
  } catch (const H5::Exception& e) {
    throw std::runtime_error(fmt::format("{}: {}: {}", file, norm, h5_message(e)));
  }
}

double read_attribute(const std::string& file, const std::string& object, const std::string& name) {
  H5::H5File f = open_for_reading(file);
  const std::string norm = normalize(object);
  try {
    if (norm != "/" && !path_exists(f.getId(), norm))
      throw std::runtime_error(fmt::format("{}: no object {}", file, norm));
    if (H5Aexists_by_name(f.getId(), norm.c_str(), name.c_str(), H5P_DEFAULT) <= 0)
      throw std::runtime_error(fmt::format("{}: {} has no attribute {}", file, norm, name));
    hid_t a = H5Aopen_by_name(f.getId(), norm.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
    double v = 0;
    const herr_t rc = H5Aread(a, H5T_NATIVE_DOUBLE, &v);
    H5Aclose(a);
    if (rc < 0) throw std::runtime_error(fmt::format("{}: {}: attribute {} is not a number", file, norm, name));
    return v;
  } catch (const H5::Exception& e) {
    throw std::runtime_error(fmt::format("{}: {}: {}", file, norm, h5_message(e)));
  }
}

std::map<std::string, std::string> read_string_attributes(const std::string& file,
                                                          const std::string& object) {
  H5::H5File f = open_for_reading(file);
  const std::string norm = normalize(object);
  try {
    if (norm != "/" && !path_exists(f.getId(), norm))
      throw std::runtime_error(fmt::format("{}: no object {}", file, norm));
    std::map<std::string, std::string> out;
    auto collect = [&out](H5::H5Object& obj) {
      for (int k = 0; k < obj.getNumAttrs(); ++k) {
        H5::Attribute a = obj.openAttribute(static_cast<unsigned>(k));
        if (a.getTypeClass() != H5T_STRING) continue;
        std::string s;
        a.read(a.getStrType(), s);
        out[a.getName()] = s;
      }
    };
    if (norm != "/" && f.childObjType(norm) == H5O_TYPE_DATASET) {
      H5::DataSet d = f.openDataSet(norm);
      collect(d);
    } else {
      H5::Group g = f.openGroup(norm);
      collect(g);
    }
    return out;
  } catch (const H5::Exception& e) {
    throw std::runtime_error(fmt::format("{}: {}: {}", file, norm, h5_message(e)));
  }
}

}  // namespace wetdem
