// Small scenes built in code for the renderer-core tests.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/core/scene_desc.h"

namespace tilecast::testing {

inline uint32_t AddMaterial(SceneDesc& scene, MaterialDesc material) {
  scene.materials.push_back(std::move(material));
  return uint32_t(scene.materials.size() - 1);
}

inline MaterialDesc Diffuse(Rgb color) {
  MaterialDesc m;
  m.name = "diffuse";
  m.diffuse = color;
  return m;
}

inline MaterialDesc Emissive(Rgb emission) {
  MaterialDesc m;
  m.name = "emissive";
  m.diffuse = Rgb(0.0f);
  m.emission = emission;
  return m;
}

// Adds `mesh` once, placed by `object_to_world`, every triangle in `material` (double: large
// offsets stay exact until the renderer rebases them around the camera).
inline void AddMesh(SceneDesc& scene, std::shared_ptr<MeshData> mesh,
                    const glm::dmat4& object_to_world, uint32_t material) {
  mesh->triangle_materials.assign(mesh->triangles.size(), material);
  scene.meshes.push_back(std::move(mesh));
  MeshInstanceDesc instance;
  instance.mesh = uint32_t(scene.meshes.size() - 1);
  instance.object_to_world = object_to_world;
  scene.mesh_instances.push_back(instance);
}

// A two-triangle rectangle: corner + [0,1]*edge_u + [0,1]*edge_v, front side edge_u x edge_v.
inline void AddQuad(SceneDesc& scene, glm::dvec3 corner, glm::dvec3 edge_u, glm::dvec3 edge_v,
                    uint32_t material) {
  auto mesh = std::make_shared<MeshData>();
  mesh->name = "quad" + std::to_string(scene.meshes.size());
  mesh->positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  mesh->triangles = {{0, 1, 2}, {0, 2, 3}};
  // A unit third axis keeps the matrix well scaled at extreme edge lengths.
  const glm::dmat4 placement(glm::dvec4(edge_u, 0.0), glm::dvec4(edge_v, 0.0),
                             glm::dvec4(glm::normalize(glm::cross(edge_u, edge_v)), 0.0),
                             glm::dvec4(corner, 1.0));
  AddMesh(scene, std::move(mesh), placement, material);
}

inline std::shared_ptr<const RenderScene> Build(const SceneDesc& desc) {
  auto scene = BuildRenderScene(desc);
  if (!scene.ok()) throw std::runtime_error(std::string(scene.status().message()));
  return *scene;
}

inline RenderSettings Settings(int width, int height, int spp = 1, int max_depth = 5) {
  RenderSettings s;
  s.width = width;
  s.height = height;
  s.spp = spp;
  s.max_depth = max_depth;
  return s;
}

inline Image RenderWhole(const RenderScene& scene, const RenderSettings& settings,
                         RenderStats* stats = nullptr) {
  Image image(settings.width, settings.height);
  const TileRect all{0, 0, settings.width, settings.height};
  const absl::Status status = RenderTile(scene, settings, all, nullptr, image.rgba, stats);
  if (!status.ok()) throw std::runtime_error(std::string(status.message()));
  return image;
}

}  // namespace tilecast::testing
