find_package(GTest REQUIRED)
include(GoogleTest)
add_executable(tethersim_tests
  campaign/campaign_test.cpp
  campaign/hostile_campaign_test.cpp
  campaign/worst_test.cpp
  campaign/subset_campaign_test.cpp
  campaign/rerun_test.cpp
  cli/cli_test.cpp
  cli/hostile_cli_test.cpp
  unit/case_reader_test.cpp
  unit/controller_test.cpp
  unit/ida_integrator_test.cpp
  unit/sensors_test.cpp
  unit/simulation_test.cpp
  unit/sobol_test.cpp
  unit/subset_test.cpp
  unit/hold_response_test.cpp
  unit/serial_vector_ops_test.cpp
  unit/jacobian_test.cpp
  unit/growing_dataset_test.cpp
  unit/run_writer_test.cpp
  unit/sparse_pattern_test.cpp
  validation/attitude_test.cpp
  validation/gyrostat_test.cpp
  validation/stick_slip_test.cpp
  validation/controller_extensions_test.cpp
  validation/hostile_physics_test.cpp
  validation/linearize_test.cpp
  validation/lumped_tether_test.cpp
  validation/orbit_test.cpp
  validation/paper_closed_loop_test.cpp
  validation/payout_brake_test.cpp
  validation/sampled_loop_test.cpp
  validation/payout_runaway_test.cpp
  validation/paper_open_loop_test.cpp
  validation/sampled_control_tolerance_test.cpp
  validation/spring_mass_test.cpp
)
target_include_directories(tethersim_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(tethersim_tests PRIVATE tethersim_core SUNDIALS::nvecserial GTest::gtest_main ${TETHERSIM_HDF5_LIBRARIES})
target_compile_definitions(tethersim_tests PRIVATE
  TETHERSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TETHERSIM_BINARY="$<TARGET_FILE:tethersim>")
add_dependencies(tethersim_tests tethersim)
gtest_discover_tests(tethersim_tests DISCOVERY_TIMEOUT 60)
add_test(NAME PlotScript.WritesPngForSingleAndLumpedRuns
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/plot_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
add_test(NAME PlotScript.CampaignFiguresForAGridAndMonteCarloCampaign
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/plot_campaign_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
add_test(NAME Report.AHeadlessBrowserLoadsPrintsAndReadsTheReport
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/report/report_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
set_tests_properties(Report.AHeadlessBrowserLoadsPrintsAndReadsTheReport PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 400)
add_test(NAME PlotScript.EveryScriptOnACampaignWithVariantsAGridAndFailures
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/plot_every_script_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
add_test(NAME Readme.TheWalkthroughRunsAsWritten
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/readme_walkthrough_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
set_tests_properties(Readme.TheWalkthroughRunsAsWritten PROPERTIES TIMEOUT 600)
add_test(NAME Readme.TheH5pySnippetReadsACampaignWithVariants
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/readme_h5py_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
add_test(NAME PlotScript.ControllersCampaignFigureAndTable
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/plot_controllers_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
add_test(NAME PlotScript.TumblingCampaignFigureAndTable
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/plot_tumbling_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
add_test(NAME BenchCompare.FlagsASignificantSlowdownOnly
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_compare_test.sh ${PROJECT_SOURCE_DIR})
if(TETHERSIM_MPI)
  find_program(MPIRUN NAMES mpirun REQUIRED)
  foreach(t two_ranks_equal_one_process resume_with_other_rank_counts lost_rank_keeps_checkpoint
            rank0_error_ends_every_rank)
    add_test(NAME Mpi.${t} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_test.sh ${t} $<TARGET_FILE:tethersim>
                                   ${PROJECT_SOURCE_DIR})
    set_tests_properties(Mpi.${t} PROPERTIES LABELS mpi RUN_SERIAL TRUE TIMEOUT 600)
  endforeach()
endif()
# A consumer of the installed library links it without the sanitizer
# runtime, so the install test runs in the plain builds only.
if(NOT TETHERSIM_SANITIZE)
  add_test(NAME Install.MainJobManCompletionAndPackageConfigFromATemporaryPrefix
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(Install.MainJobManCompletionAndPackageConfigFromATemporaryPrefix PROPERTIES
                       LABELS "install;long" TIMEOUT 600)
endif()
add_test(NAME Install.VersionFromGitOrArchive COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/version_test.sh ${PROJECT_SOURCE_DIR})
if(TARGET tethersim_python)
  add_test(NAME Python.ModuleAgainstTheCliKeysInterruptAndSweep
           COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/python/tests)
  set_tests_properties(Python.ModuleAgainstTheCliKeysInterruptAndSweep PROPERTIES
                       ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:tethersim_python>;TETHERSIM_BINARY=$<TARGET_FILE:tethersim>;TETHERSIM_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
                       TIMEOUT 300)
endif()
add_test(NAME ParaView.XdmfSidecarOpensWithTheRunFilesTensions
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/paraview/xdmf_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
set_tests_properties(ParaView.XdmfSidecarOpensWithTheRunFilesTensions PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 400)
add_test(NAME PlotScript.AnimationMp4GifAndFallback
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/plot/animate_test.sh $<TARGET_FILE:tethersim> ${PROJECT_SOURCE_DIR})
set_tests_properties(PlotScript.AnimationMp4GifAndFallback PROPERTIES TIMEOUT 300)
