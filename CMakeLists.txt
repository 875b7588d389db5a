cmake_minimum_required(VERSION 3.25)
project(wetdem VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(WETDEM_WERROR "Treat warnings as errors" OFF)
option(WETDEM_TESTS "Build the tests" ON)
option(WETDEM_BENCH "Build the benchmarks" ON)
# The engine is built for the machine it runs on (as HPC codes usually are); turn this off to
# build a binary for another x86-64 machine.
option(WETDEM_NATIVE "Optimise for this machine's CPU (-march=native)" ON)
# Checked builds (scripts/run-sanitizers.sh, scripts/run-fuzz.sh): every target, tests included,
# with AddressSanitizer and UndefinedBehaviorSanitizer; an undefined-behaviour report aborts.
option(WETDEM_SANITIZE "Build with -fsanitize=address,undefined" OFF)
# libFuzzer targets over the scene and study readers (tests/fuzz/); clang only, implies
# WETDEM_SANITIZE and instruments every target for coverage.
option(WETDEM_FUZZ "Build the libFuzzer targets (clang)" OFF)

if(WETDEM_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "WETDEM_FUZZ needs clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
endif()
if(WETDEM_SANITIZE OR WETDEM_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(WETDEM_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Everything comes from Debian packages (scripts/install-deps.sh); nothing is downloaded.
find_package(OpenMP REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(SQLite3 REQUIRED)
find_package(GSL REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
find_package(CLI11 2 REQUIRED)
find_package(fmt 9 REQUIRED)

add_library(wetdem_warnings INTERFACE)
target_compile_options(wetdem_warnings INTERFACE -Wall -Wextra -Wpedantic
  $<$<BOOL:${WETDEM_WERROR}>:-Werror>)

# Version and git commit, recorded in every run file. The commit is taken at build time, not at
# configure time, so a binary built after a commit records that commit.
configure_file(engine/version.hpp.in ${CMAKE_BINARY_DIR}/generated/wetdem/version.hpp @ONLY)
set(WETDEM_GIT_COMMIT_CPP ${CMAKE_BINARY_DIR}/generated/git_commit.cpp)
add_custom_target(wetdem_git_commit ALL
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${WETDEM_GIT_COMMIT_CPP}
          -P ${CMAKE_SOURCE_DIR}/cmake/git_commit.cmake
  BYPRODUCTS ${WETDEM_GIT_COMMIT_CPP}
  COMMENT "git commit of the build"
  VERBATIM)

# General helpers that depend on nothing of ours (common/README.md).
add_library(wetdem_common STATIC
  common/utc.cpp
  common/host.cpp
  common/atomic_file.cpp
  ${WETDEM_GIT_COMMIT_CPP}
)
add_dependencies(wetdem_common wetdem_git_commit)
target_include_directories(wetdem_common PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(wetdem_common PUBLIC fmt::fmt PRIVATE wetdem_warnings)

add_library(wetdem_engine STATIC
  engine/material.cpp
  engine/restitution.cpp
  engine/neighbor.cpp
  engine/system.cpp
  engine/system_domains.cpp
  engine/system_state.cpp
  engine/pair_loop.cpp
  engine/contact/batch.cpp
  engine/scene.cpp
  engine/scene_reader.cpp
  engine/toml_input.cpp
  engine/cell.cpp
  engine/health.cpp
  engine/observers/sphere_box.cpp
  engine/observers/surface.cpp
  engine/observers/series.cpp
  engine/observers/fields.cpp
  engine/observers/stress.cpp
  engine/observers/stationarity.cpp
)
target_include_directories(wetdem_engine PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
if(WETDEM_NATIVE)
  target_compile_options(wetdem_engine PRIVATE -march=native)
endif()
# sqrt without errno: the same results, no error branch after every square root. No trapping
# floating-point exceptions (they are never enabled): the same results, and the branch-free
# contact batch (engine/contact/batch.hpp) may compute both sides of a select, so it vectorises.
target_compile_options(wetdem_engine PRIVATE -fno-math-errno -fno-trapping-math)
# The contact batch and the pair loop: pre-allocation instruction scheduling (see
# engine/contact/batch.cpp; the pair loop's passes gain about 3 % dry); GCC's flags (clang builds
# only the fuzz targets). Scheduling does not change results.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set_source_files_properties(engine/contact/batch.cpp engine/pair_loop.cpp PROPERTIES
    COMPILE_OPTIONS "-fschedule-insns;-fsched-pressure")
endif()
target_link_libraries(wetdem_engine PUBLIC OpenMP::OpenMP_CXX tomlplusplus::tomlplusplus fmt::fmt
  GSL::gsl PRIVATE wetdem_warnings)

add_library(wetdem_db STATIC
  db/run_file.cpp
  db/checkpoint.cpp
  db/catalogue.cpp
)
target_include_directories(wetdem_db PUBLIC ${CMAKE_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
target_link_libraries(wetdem_db PUBLIC wetdem_common wetdem_engine SQLite::SQLite3 ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES}
  PRIVATE wetdem_warnings)

# The run layer (run/README.md): running a scene to its run file, the observers, the run file's
# layout.
add_library(wetdem_run STATIC
  run/run_record.cpp
  run/observers.cpp
  run/driver.cpp
)
target_include_directories(wetdem_run PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(wetdem_run PUBLIC wetdem_common wetdem_engine wetdem_db fmt::fmt PRIVATE wetdem_warnings)

add_library(wetdem_study STATIC
  study/study_file.cpp
  study/canonical.cpp
  study/results.cpp
  study/study_dir.cpp
  study/worker.cpp
  study/worker_status.cpp
  study/scheduler.cpp
  study/progress.cpp
  study/slurm.cpp
  study/analysis.cpp
  study/findings.cpp
  study/regime.cpp
  study/accuracy.cpp
  study/check.cpp
)
target_include_directories(wetdem_study PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(wetdem_study PUBLIC wetdem_common wetdem_engine wetdem_db wetdem_run fmt::fmt tomlplusplus::tomlplusplus
  GSL::gsl PRIVATE wetdem_warnings)

add_library(wetdem_reports STATIC
  reports/svg.cpp
  reports/plot.cpp
  reports/snapshot_figure.cpp
  reports/regime_figures.cpp
  reports/report.cpp
)
target_include_directories(wetdem_reports PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(wetdem_reports PUBLIC wetdem_db wetdem_study fmt::fmt PRIVATE wetdem_warnings)

add_executable(wetdem cli/main.cpp cli/run_command.cpp cli/study_command.cpp cli/bench_command.cpp
  cli/accuracy_command.cpp cli/snapshot_command.cpp)
target_link_libraries(wetdem PRIVATE wetdem_engine wetdem_db wetdem_run wetdem_study wetdem_reports CLI11::CLI11
  wetdem_warnings)

if(WETDEM_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(WETDEM_BENCH)
  add_subdirectory(bench)
endif()
if(WETDEM_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
