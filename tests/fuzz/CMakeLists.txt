# libFuzzer targets over the scene and study readers (-DWETDEM_FUZZ=ON, clang only; the whole
# build is then instrumented, see the top-level CMakeLists.txt). scripts/run-fuzz.sh builds and
# runs them.
foreach(target fuzz_scene fuzz_study)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE wetdem_engine wetdem_study wetdem_warnings)
  target_compile_definitions(${target} PRIVATE WETDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
