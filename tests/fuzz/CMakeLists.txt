# libFuzzer targets over the scene and study readers and past them (-DWETDEM_FUZZ=ON, clang only;
# the whole build is then instrumented, see the top-level CMakeLists.txt). scripts/run-fuzz.sh
# builds and runs them. fuzz_run and fuzz_study run what the readers accept through the `run` and
# `bench` subcommands, compiled here from cli/ (only these, not the whole binary).
add_library(fuzz_cli OBJECT ${CMAKE_SOURCE_DIR}/cli/run_command.cpp
  ${CMAKE_SOURCE_DIR}/cli/bench_command.cpp ${CMAKE_SOURCE_DIR}/cli/accuracy_command.cpp)
target_link_libraries(fuzz_cli PUBLIC wetdem_engine wetdem_db wetdem_study wetdem_reports CLI11::CLI11
  PRIVATE wetdem_warnings)
foreach(target fuzz_scene fuzz_study fuzz_run)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE wetdem_engine wetdem_study wetdem_warnings)
  target_compile_definitions(${target} PRIVATE WETDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_study PRIVATE fuzz_cli)
target_link_libraries(fuzz_run PRIVATE fuzz_cli)
