# The scene loader: JSON scene files (docs/scene-format.md) and the meshes they reference
# (via assimp) into a validated tilecast::SceneDesc.
add_library(tilecast_scene
  confined_path.cpp
  json_fields.cpp
  json_text.cpp
  material_light_parser.cpp
  mesh_import.cpp
  mesh_normals.cpp
  mesh_validation.cpp
  object_parser.cpp
  ply_reader.cpp
  scene_dependencies.cpp
  scene_loader.cpp
  transform_parser.cpp
)
add_library(tilecast::scene ALIAS tilecast_scene)
target_link_libraries(tilecast_scene
  PUBLIC tilecast::core absl::status absl::statusor
  PRIVATE tilecast::types nlohmann_json::nlohmann_json assimp::assimp absl::strings absl::str_format
          tilecast::warnings tilecast::opt)
