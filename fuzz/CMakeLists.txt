# libFuzzer targets for the readers of untrusted files (scripts/fuzz.sh builds and runs them).
foreach(t pickle torch_archive safetensors)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_link_libraries(fuzz_${t} PRIVATE prix_io prix_core)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()

# Readers of dataset files and configs (prix's own formats).
add_executable(fuzz_scene_json fuzz_scene_json.cpp)
target_link_libraries(fuzz_scene_json PRIVATE prix_scene)
add_executable(fuzz_world_config fuzz_world_config.cpp)
target_link_libraries(fuzz_world_config PRIVATE prix_world)
add_executable(fuzz_jpeg fuzz_jpeg.cpp)
add_executable(fuzz_navsim_case fuzz_navsim_case.cpp)
target_link_libraries(fuzz_navsim_case PRIVATE prix_eval)
target_link_libraries(fuzz_jpeg PRIVATE prix_core)
# NAVSIM / OpenScene logs and nuPlan GeoPackage geometry blobs (the blob decoder's header is
# internal to src/scene, see src/scene/gpkg_geometry.h).
add_executable(fuzz_navsim_log fuzz_navsim_log.cpp)
target_link_libraries(fuzz_navsim_log PRIVATE prix_scene)
add_executable(fuzz_gpkg_geometry fuzz_gpkg_geometry.cpp)
target_link_libraries(fuzz_gpkg_geometry PRIVATE prix_scene)
# The trajectories file of `prix eval --agent FILE` (JSON and safetensors), scored against one
# golden case.
add_executable(fuzz_trajectories fuzz_trajectories.cpp)
target_link_libraries(fuzz_trajectories PRIVATE prix_eval)
target_compile_definitions(fuzz_trajectories PRIVATE
  PRIX_FUZZ_SCENE="${PROJECT_SOURCE_DIR}/tests/fixtures/golden/navsim-v1.1/01_straight_good.json")
# Training recipe and model config YAML. prix_train and prix_model are torch-heavy libraries; the
# target compiles only their config readers (and optim.cpp for the schedule names and lr, which
# needs LibTorch to link) instead of building both libraries, prix_data and prix_infer with the
# sanitizers.
add_executable(fuzz_train_config fuzz_train_config.cpp ${PROJECT_SOURCE_DIR}/src/train/train_config.cpp
  ${PROJECT_SOURCE_DIR}/src/train/optim.cpp ${PROJECT_SOURCE_DIR}/src/model/config.cpp)
target_link_libraries(fuzz_train_config PRIVATE prix_core ${TORCH_LIBRARIES})
# nuScenes tables: one of the fixture's 11 tables replaced by the input, the rest read from it.
add_executable(fuzz_nuscenes_tables fuzz_nuscenes_tables.cpp)
target_link_libraries(fuzz_nuscenes_tables PRIVATE prix_scene)
target_compile_definitions(fuzz_nuscenes_tables PRIVATE PRIX_FUZZ_NUSCENES="${PROJECT_SOURCE_DIR}/tests/fixtures/nuscenes-mini")
# The plain-name rule and the under-root checks every dataset path goes through (core/safe_name.h).
add_executable(fuzz_safe_name fuzz_safe_name.cpp)
target_link_libraries(fuzz_safe_name PRIVATE prix_core)
foreach(t scene_json world_config jpeg navsim_case navsim_log gpkg_geometry trajectories train_config nuscenes_tables safe_name)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
