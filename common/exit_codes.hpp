#pragma once
// The exit codes of `wetdem` and of its workers, named once: the commands return them (cli/) and
// the schedulers classify a finished `wetdem run` by them (study/worker.hpp).
namespace wetdem {

inline constexpr int kExitOk = 0;
inline constexpr int kExitError = 1;     // a runtime error (or some run of a campaign failed)
inline constexpr int kExitBadInput = 2;  // bad input (command line, scene, study file)
// A write failed for want of space or by an I/O error (db/run_file.hpp StorageError): nothing was
// replaced, the last good checkpoint is kept, and the same command resumes once it is fixed.
inline constexpr int kExitStorage = 75;        // EX_TEMPFAIL of sysexits.h
inline constexpr int kExitInterrupted = 130;   // stopped by a signal (128 + SIGINT)

}  // namespace wetdem
