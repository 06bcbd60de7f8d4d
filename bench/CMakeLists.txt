add_executable(tethersim_bench bench_runs.cpp)
target_include_directories(tethersim_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(tethersim_bench PRIVATE tethersim_core benchmark::benchmark)
target_compile_definitions(tethersim_bench PRIVATE TETHERSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# BM_Process spawns the command-line program: the whole process, start-up and
# output included, as a user waits for it.
add_dependencies(tethersim_bench tethersim)
target_compile_definitions(tethersim_bench PRIVATE TETHERSIM_BINARY="$<TARGET_FILE:tethersim>")
