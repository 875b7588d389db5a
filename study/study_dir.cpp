#include "study/study_dir.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "common/atomic_file.hpp"
#include "db/catalogue.hpp"
#include "study/study_file.hpp"

namespace fs = std::filesystem;

namespace wetdem {

std::string default_study_dir(const StudySpec& spec) { return (fs::current_path() / spec.name).string(); }

int try_lock_run(const std::string& dir, const std::string& id) {
  const fs::path p = StudyDir(dir).run(id).lock();
  const int fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error(fmt::format("{}: cannot open: {}", p.string(), std::strerror(errno)));
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool run_is_locked(const std::string& dir, const std::string& id) {
  const fs::path p = StudyDir(dir).run(id).lock();
  if (!fs::exists(p)) return false;
  const int fd = ::open(p.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool locked = flock(fd, LOCK_SH | LOCK_NB) != 0;
  ::close(fd);
  return locked;
}

int register_study(const StudySpec& spec, const std::vector<RunPlan>& plans, const std::string& dir) {
  const StudyDir sd(dir);
  fs::create_directories(sd.runs());
  Catalogue cat = Catalogue::open(sd.catalogue().string());
  std::string text;
  {
    std::ifstream in(spec.file);
    std::stringstream ss;
    ss << in.rdbuf();
    text = ss.str();
  }
  cat.upsert_study(spec.name, fs::absolute(spec.file).string(), text, spec.bond_convention.statement(),
                   spec.scene_keys);
  int added = 0;
  for (const RunPlan& p : plans) {
    const RunDir rd = sd.run(p.id);
    fs::create_directories(rd.path);
    // The scene as resolved, written before the run is listed: a listed run always has one.
    if (!fs::exists(rd.scene())) write_file_atomic(rd.scene().string(), p.scene.text);
    CatalogueRun r;
    r.id = p.id;
    r.scene_text = p.scene.text;
    r.canonical = p.canonical;
    r.bond = p.bond;
    r.gamma = p.gamma;
    r.rho_p = p.rho_p;
    r.v_shear = p.v_shear;
    r.damping_an = p.damping_an;
    r.seed = static_cast<std::int64_t>(p.seed);
    r.replica = p.replica;
    r.particles = p.mobile_particles;
    r.estimated_particle_steps = p.estimated_particle_steps;
    for (const auto& [key, value] : p.scene_values) r.scene[key] = value;
    if (cat.add_run(spec.name, p.index, r)) ++added;
  }
  return added;
}

}  // namespace wetdem
