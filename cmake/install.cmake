# Install rules, the CMake package config (find_package(tethersim) gives
# tethersim::core), the man page and bash completion generated from the
# built binary's own help and key table, and the Debian package (CPack).
include(CMakePackageConfigHelpers)

install(TARGETS tethersim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS tethersim_hdf5_static EXPORT tethersimTargets)
install(TARGETS tethersim_core EXPORT tethersimTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/tethersim DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT tethersimTargets NAMESPACE tethersim:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tethersim)
set(TETHERSIM_CONFIG_MPI ${TETHERSIM_MPI})
configure_package_config_file(cmake/tethersimConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/tethersimConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tethersim)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/tethersimConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tethersimConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/tethersimConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tethersim)

# Cases and the user-facing scripts; the scripts find what they need beside
# themselves (scripts/slurm) or on PATH (tethersim), never in a source tree.
install(DIRECTORY cases DESTINATION ${CMAKE_INSTALL_DATADIR}/tethersim)
install(PROGRAMS scripts/plot_run.py scripts/plot_campaign.py scripts/plot_bench.py scripts/bench_compare.py
                 scripts/h5_same.py scripts/plot_towing.py scripts/plot_tumbling.py scripts/animate_run.py
        DESTINATION ${CMAKE_INSTALL_DATADIR}/tethersim/scripts)
install(FILES scripts/atomic_output.py scripts/campaign_outcomes.py  # the plots' atomic writes and lost outcomes
        DESTINATION ${CMAKE_INSTALL_DATADIR}/tethersim/scripts)
install(PROGRAMS scripts/slurm/array.sbatch scripts/slurm/merge.sbatch scripts/slurm/mpi.sbatch scripts/slurm/submit.sh
        DESTINATION ${CMAKE_INSTALL_DATADIR}/tethersim/scripts/slurm)
install(FILES README.md LICENSE CHANGELOG.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# tethersim(1) and the bash completion, from `tethersim --help`, each
# subcommand's --help and `tethersim keys`: one source, the binary.
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/tethersim.1.gz ${CMAKE_CURRENT_BINARY_DIR}/tethersim.bash-completion
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_manpage.sh $<TARGET_FILE:tethersim> ${CMAKE_CURRENT_BINARY_DIR}/tethersim.1
  COMMAND gzip -9nf ${CMAKE_CURRENT_BINARY_DIR}/tethersim.1
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_completion.sh $<TARGET_FILE:tethersim>
          ${CMAKE_CURRENT_BINARY_DIR}/tethersim.bash-completion
  DEPENDS tethersim ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_manpage.sh ${CMAKE_CURRENT_SOURCE_DIR}/scripts/make_completion.sh
  COMMENT "tethersim(1) and bash completion from the binary's help"
  VERBATIM)
add_custom_target(tethersim_docs ALL DEPENDS ${CMAKE_CURRENT_BINARY_DIR}/tethersim.1.gz
                                             ${CMAKE_CURRENT_BINARY_DIR}/tethersim.bash-completion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tethersim.1.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/tethersim.bash-completion
        DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions RENAME tethersim)

# The Debian package: `cpack -G DEB` in the build folder (scripts/package.sh).
# Shared-library dependencies come from dpkg-shlibdeps; the plot scripts'
# Python modules are not shared libraries and are named here.
set(CPACK_PACKAGE_NAME tethersim)
set(CPACK_PACKAGE_VENDOR "tethersim developers")
set(CPACK_PACKAGE_CONTACT "tethersim developers <tethersim@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_RESOURCE_FILE_LICENSE ${CMAKE_CURRENT_SOURCE_DIR}/LICENSE)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_GENERATOR DEB)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "python3-h5py, python3-numpy, python3-matplotlib")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "slurm-client, openmpi-bin")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
    "Simulator of a platform, drum, servo motor and tether capturing a target: the paper's electromechanical model and double closed-loop tension controller, a lumped-mass 3-D tether solved as one DAE (SUNDIALS IDA, KLU), and Monte Carlo campaigns over OpenMP threads, writing HDF5.")
include(CPack)
