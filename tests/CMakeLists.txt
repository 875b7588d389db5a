find_package(GTest REQUIRED)
include(GoogleTest)

# unit: laws against closed forms, parsers, storage. validation: physics against analytic or
# independent results (quick ones; the long ones carry the label "long" and CI skips them).
# regression: stored forces and determinism.
add_executable(wetdem_unit_tests
  unit/test_contact_laws.cpp
  unit/test_materials.cpp
  unit/test_neighbor.cpp
  unit/test_scene.cpp
  unit/test_run_file.cpp
  unit/test_run_record.cpp
  unit/test_catalogue.cpp
  unit/test_health.cpp
  unit/test_sphere_box.cpp
  unit/test_surface.cpp
  unit/test_fields.cpp
  unit/test_stress.cpp
  unit/test_svg.cpp
  unit/test_plot.cpp
  unit/test_report.cpp
  unit/test_study.cpp
  unit/test_progress.cpp
  unit/test_slurm.cpp
  unit/test_worker.cpp
  unit/test_analysis.cpp
  unit/test_analysis_bootstrap.cpp
  unit/test_analysis_collapse.cpp
  unit/test_findings.cpp
  unit/test_band_bulk.cpp
  unit/test_regime.cpp
  unit/test_accuracy.cpp
  unit/test_storage.cpp
)
target_link_libraries(wetdem_unit_tests PRIVATE wetdem_engine wetdem_db wetdem_run wetdem_reports wetdem_study
  GTest::gtest_main wetdem_warnings)
target_compile_definitions(wetdem_unit_tests PRIVATE WETDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(wetdem_unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

add_executable(wetdem_validation_tests
  validation/test_elastic_impact.cpp
  validation/test_viscoelastic.cpp
  validation/test_energy.cpp
  validation/test_tangential.cpp
  validation/test_rolling.cpp
  validation/test_capillary.cpp
  validation/test_cell.cpp
)
target_link_libraries(wetdem_validation_tests PRIVATE wetdem_engine GSL::gsl GTest::gtest_main wetdem_warnings)
target_compile_definitions(wetdem_validation_tests PRIVATE WETDEM_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(wetdem_validation_tests PROPERTIES LABELS validation DISCOVERY_TIMEOUT 60)

add_executable(wetdem_regression_tests
  regression/test_determinism.cpp
  regression/test_checkpoint.cpp
  regression/test_batch_kernel.cpp
)
target_link_libraries(wetdem_regression_tests PRIVATE wetdem_engine wetdem_db GTest::gtest_main
  wetdem_warnings)
gtest_discover_tests(wetdem_regression_tests PROPERTIES LABELS regression DISCOVERY_TIMEOUT 60)
# A runtime that gives a parallel region fewer threads than asked (here one, for runs asking two
# and three) must still step every domain: the same trajectories, bit for bit.
add_test(NAME determinism_thread_limit
         COMMAND wetdem_regression_tests --gtest_filter=Determinism.*:CheckpointTest.Resumed*)
set_tests_properties(determinism_thread_limit PROPERTIES LABELS regression
                     ENVIRONMENT OMP_THREAD_LIMIT=1)

# stress: the engine's guards against scenes that push it (time steps past the bound, strong
# cohesion, fast shear, overlaps, zero gravity, wide size distributions); a minute or so in all.
add_executable(wetdem_stress_tests stress/test_stability.cpp)
target_link_libraries(wetdem_stress_tests PRIVATE wetdem_engine GTest::gtest_main wetdem_warnings)
gtest_discover_tests(wetdem_stress_tests PROPERTIES LABELS stress DISCOVERY_TIMEOUT 60)

# Timeouts are fail-safes against a hang, never the mechanism a test relies on (issue 14): about ten
# times a test's time on a quiet 2-core machine, so that CI on a machine kept busy by other work
# does not fail them (at a load of 15 on 2 cores, cli took over 600 s and bad_input over 120 s).
set(WETDEM_E2E_TIMEOUT 2400)

# The command line, end to end: exit codes, messages, files written or not.
add_test(NAME cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.sh $<TARGET_FILE:wetdem>
         ${CMAKE_SOURCE_DIR})
set_tests_properties(cli PROPERTIES LABELS cli TIMEOUT ${WETDEM_E2E_TIMEOUT})

# Bad input end to end: every class of bad scene, study and command line exits 2 with its exact
# one-line message (or the usage line), and nothing is written (a few seconds).
add_test(NAME bad_input COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_bad_input.sh
         $<TARGET_FILE:wetdem> ${CMAKE_SOURCE_DIR})
set_tests_properties(bad_input PROPERTIES LABELS cli TIMEOUT 600)

# wetdem study end to end: plan, a SIGTERM'd run resumed, a SIGKILL'd campaign resumed by two
# managers, compared bit for bit with an uninterrupted campaign (a few minutes on 2 cores).
add_test(NAME study COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_study.sh $<TARGET_FILE:wetdem>
         ${CMAKE_SOURCE_DIR})
set_tests_properties(study PROPERTIES LABELS cli TIMEOUT ${WETDEM_E2E_TIMEOUT})

# wetdem study report end to end: the CI study run, its report written, every figure file there,
# no external resource in the page, and headless Chromium renders it (about 2 minutes on 2 cores).
add_test(NAME report COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_report.sh $<TARGET_FILE:wetdem>
         ${CMAKE_SOURCE_DIR})
set_tests_properties(report PROPERTIES LABELS cli TIMEOUT ${WETDEM_E2E_TIMEOUT})

# wetdem bench accuracy end to end on a tiny accuracy file: table, CSV, plots, SIGTERM and resume
# to the same table, nothing rerun, bad input (about a minute on 2 cores).
add_test(NAME accuracy COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_accuracy.sh $<TARGET_FILE:wetdem>
         ${CMAKE_SOURCE_DIR})
set_tests_properties(accuracy PROPERTIES LABELS cli TIMEOUT ${WETDEM_E2E_TIMEOUT})

# The defaults' errors within the tolerances bench/README.md states (25 minutes: label long).
add_test(NAME accuracy_defaults COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_accuracy_defaults.sh
         $<TARGET_FILE:wetdem> ${CMAKE_SOURCE_DIR})
set_tests_properties(accuracy_defaults PROPERTIES LABELS "validation;long" TIMEOUT 5400)

# The Slurm backend against a real single-node Slurm (munged, slurmctld, slurmd on localhost,
# installed from Debian's packages if missing; skipped, exit 77, when that cannot be done): the CI
# study submitted, one array task cancelled with scancel and one killed midway, resubmitted, each
# run finished once with the local backend's results (about 2-4 minutes on 2 cores).
add_test(NAME slurm COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_slurm.sh $<TARGET_FILE:wetdem>
         ${CMAKE_SOURCE_DIR})
set_tests_properties(slurm PROPERTIES LABELS slurm TIMEOUT ${WETDEM_E2E_TIMEOUT} SKIP_RETURN_CODE 77)

# Storage faults (issue 9), end to end on two runs of the CI study, each script under about two
# minutes on 2 cores: run files and checkpoints damaged on disk (detected, reported with the run
# id, the previous checkpoint or a restart recorded; `study check` and --repair); a disk filled
# while runs checkpoint or write their run files (a tmpfs mounted by the test, as root; skipped,
# exit 77, when it cannot be mounted); the catalogue and the manager killed with SIGKILL at random
# moments; a study directory copied elsewhere and resumed under another host name. Every campaign
# ends bit-identical to an undisturbed one.
add_executable(wetdem_catalogue_writer support/catalogue_writer.cpp)
target_link_libraries(wetdem_catalogue_writer PRIVATE wetdem_db wetdem_warnings)
foreach(part files full kill move)
  add_test(NAME storage_${part} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_storage_${part}.sh
           $<TARGET_FILE:wetdem> ${CMAKE_SOURCE_DIR} $<TARGET_FILE:wetdem_catalogue_writer>)
  set_tests_properties(storage_${part} PROPERTIES LABELS cli TIMEOUT ${WETDEM_E2E_TIMEOUT}
                       SKIP_RETURN_CODE 77)
endforeach()
