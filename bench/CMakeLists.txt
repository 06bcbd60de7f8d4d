add_executable(tethersim_bench bench_runs.cpp)
target_include_directories(tethersim_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(tethersim_bench PRIVATE tethersim_core benchmark::benchmark)
target_compile_definitions(tethersim_bench PRIVATE TETHERSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
