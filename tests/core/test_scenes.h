// Small scenes built in code for the renderer-core tests.
#pragma once

#include <memory>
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

// A two-triangle rectangle: corner + [0,1]*edge_u + [0,1]*edge_v, front side edge_u x edge_v.
inline void AddQuad(SceneDesc& scene, glm::dvec3 corner, glm::dvec3 edge_u, glm::dvec3 edge_v,
                    uint32_t material) {
  auto mesh = std::make_shared<MeshData>();
  mesh->name = "quad" + std::to_string(scene.meshes.size());
  mesh->positions = {glm::vec3(0, 0, 0), glm::vec3(1, 0, 0), glm::vec3(1, 1, 0),
                     glm::vec3(0, 1, 0)};
  mesh->triangles = {{0, 1, 2}, {0, 2, 3}};
  mesh->triangle_materials = {material, material};
  scene.meshes.push_back(mesh);
  MeshInstanceDesc instance;
  instance.mesh = uint32_t(scene.meshes.size() - 1);
  instance.object_to_world =
      glm::dmat4(glm::dvec4(edge_u, 0.0), glm::dvec4(edge_v, 0.0),
                 glm::dvec4(glm::cross(edge_u, edge_v), 0.0), glm::dvec4(corner, 1.0));
  scene.mesh_instances.push_back(instance);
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
