// Mesh import, BVH build and primary-ray time against triangle count: tilecast's PLY reader
// (worker/scene/ply_reader.cpp) side by side with assimp 5.2 reading the same binary PLY the way
// the loader used to (Triangulate | JoinIdenticalVertices | ValidateDataStructure), then the
// Embree BVH built from the mesh read and primary rays traced through it (RenderFrame, 1 spp,
// depth 0, no lights: one closest hit per pixel). The meshes are displaced icospheres generated
// here, 20 * 4^level triangles (level 9: 5,242,880, the large mesh of issue 8), filling most of
// the view. Runs alternate between the two readers; medians are printed as CSV lines, a
// Markdown table and, with --summary, a CSV of one row per mesh for
// bench/core/plot_mesh_scaling.py.
#include "worker/scene/mesh_import.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <sys/resource.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <assimp/Importer.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <unordered_map>
#include <vector>

#include "worker/core/render.h"
#include "worker/core/render_scene.h"

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

// An icosphere subdivided `level` times, its vertices pushed out by a smooth bump pattern so
// that the BVH sees a surface, not a perfect sphere.
tilecast::MeshData DisplacedIcosphere(int level) {
  tilecast::MeshData mesh;
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  mesh.positions = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  mesh.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int l = 0; l < level; ++l) {
    std::unordered_map<uint64_t, uint32_t> midpoints;
    midpoints.reserve(mesh.triangles.size() * 2);
    const auto midpoint = [&](uint32_t a, uint32_t b) {
      const uint64_t key = (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
      auto [it, inserted] = midpoints.try_emplace(key, uint32_t(mesh.positions.size()));
      if (inserted) mesh.positions.push_back(0.5f * (mesh.positions[a] + mesh.positions[b]));
      return it->second;
    };
    std::vector<std::array<uint32_t, 3>> finer;
    finer.reserve(mesh.triangles.size() * 4);
    for (const auto& [a, b, c] : mesh.triangles) {
      const uint32_t ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      finer.push_back({a, ab, ca});
      finer.push_back({b, bc, ab});
      finer.push_back({c, ca, bc});
      finer.push_back({ab, bc, ca});
    }
    mesh.triangles = std::move(finer);
  }
  for (glm::vec3& p : mesh.positions) {
    const glm::vec3 n = glm::normalize(p);
    p = n * (1.0f + 0.05f * std::sin(7 * n.x) * std::sin(9 * n.y) * std::sin(11 * n.z));
  }
  return mesh;
}

void WriteBinaryPly(const tilecast::MeshData& mesh, const std::filesystem::path& path) {
  std::ofstream out(path, std::ios::binary);
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << mesh.positions.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face "
      << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  out.write(reinterpret_cast<const char*>(mesh.positions.data()),
            std::streamsize(mesh.positions.size() * sizeof(glm::vec3)));
  for (const auto& triangle : mesh.triangles) {
    const char corners = 3;
    out.write(&corners, 1);
    out.write(reinterpret_cast<const char*>(triangle.data()), 12);
  }
}

struct Timing {
  std::vector<double> ours, assimp, build, ray_ns;
  size_t bvh_bytes = 0;
  size_t mesh_bytes = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"PLY import and BVH build time against triangle count"};
  std::vector<int> levels = {3, 5, 7, 9};
  int runs = 5;
  bool no_assimp = false;
  std::string dir =
      (std::filesystem::temp_directory_path() / "tilecast-bench-mesh-import").string();
  app.add_option("--levels", levels, "Icosphere subdivision levels (20 * 4^level triangles)");
  app.add_option("--runs", runs, "Alternating runs per reader and level")->check(CLI::Range(1, 50));
  app.add_option("--dir", dir, "Scratch folder for the generated PLY files (removed at the end)");
  int size = 512;
  int threads = 2;
  std::string summary;
  app.add_option("--size", size, "Image width and height for the primary rays")
      ->check(CLI::Range(16, 4096));
  app.add_option("--threads", threads, "Render threads for the primary rays")
      ->check(CLI::Range(1, 256));
  app.add_option("--summary", summary, "Write the medians, one row per mesh, to this CSV file");
  std::string write_only;
  app.add_option("--write", write_only,
                 "Only write the mesh of the first --levels entry to this PLY file, and exit");
  app.add_flag("--no-assimp", no_assimp,
               "Time tilecast's reader only, so that the peak RSS printed is its own");
  CLI11_PARSE(app, argc, argv);
  if (!write_only.empty()) {
    WriteBinaryPly(DisplacedIcosphere(levels.at(0)), write_only);
    return 0;
  }
  std::filesystem::create_directories(dir);

  std::printf("level,triangles,run,reader,seconds\n");
  struct Row {
    int level;
    size_t triangles;
    Timing timing;
  };
  std::vector<Row> rows;
  for (const int level : levels) {
    const tilecast::MeshData generated = DisplacedIcosphere(level);
    const std::filesystem::path file = std::filesystem::path(dir) / "icosphere.ply";
    WriteBinaryPly(generated, file);
    Row row{level, generated.triangles.size(), {}};
    const bool with_assimp = !no_assimp;
    for (int run = 0; run < runs; ++run) {
      {
        const auto start = Clock::now();
        auto imported = tilecast::scene_internal::ImportMeshFile(file, "icosphere.ply",
                                                                 std::filesystem::canonical(dir));
        const double seconds = Seconds(start);
        if (!imported.ok()) {
          std::cerr << "error: " << imported.status() << "\n";
          return 1;
        }
        row.timing.ours.push_back(seconds);
        std::printf("%d,%zu,%d,tilecast,%.6f\n", level, row.triangles, run, seconds);
        const tilecast::MeshData& mesh = *imported->mesh;
        row.timing.mesh_bytes = mesh.positions.size() * sizeof(glm::vec3) +
                                mesh.triangles.size() * sizeof(mesh.triangles[0]);
        // The BVH from the mesh read, as a worker builds it for a job.
        tilecast::SceneDesc desc;
        desc.meshes.push_back(imported->mesh);
        desc.materials.push_back(tilecast::MaterialDesc{});
        tilecast::MeshInstanceDesc instance;
        instance.mesh = 0;
        instance.material = 0;
        desc.mesh_instances.push_back(instance);
        desc.camera.eye = {0.0, 0.0, 2.6};  // The sphere of radius ~1 fills most of the view.
        const auto build_start = Clock::now();
        auto scene = tilecast::BuildRenderScene(desc);
        const double build_seconds = Seconds(build_start);
        if (!scene.ok()) {
          std::cerr << "error: " << scene.status() << "\n";
          return 1;
        }
        row.timing.build.push_back(build_seconds);
        row.timing.bvh_bytes = size_t((*scene)->bvh_bytes());
        std::printf("%d,%zu,%d,bvh_build,%.6f\n", level, row.triangles, run, build_seconds);
        tilecast::RenderSettings settings;
        settings.width = size;
        settings.height = size;
        settings.spp = 1;
        settings.max_depth = 0;
        tilecast::FrameOptions options;
        options.threads = threads;
        std::vector<double> frames;
        for (int frame = 0; frame < 3; ++frame) {
          auto rendered = tilecast::RenderFrame(**scene, settings, options);
          if (!rendered.ok()) {
            std::cerr << "error: " << rendered.status() << "\n";
            return 1;
          }
          frames.push_back(rendered->seconds / double(rendered->stats.primary_rays) * 1e9);
        }
        row.timing.ray_ns.push_back(Median(frames));
        std::printf("%d,%zu,%d,primary_ns_per_ray,%.3f\n", level, row.triangles, run,
                    row.timing.ray_ns.back());
      }
      if (with_assimp) {
        const auto start = Clock::now();
        Assimp::Importer importer;
        const aiScene* scene = importer.ReadFile(
            file.string(), aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                               aiProcess_ValidateDataStructure);
        const double seconds = Seconds(start);
        if (scene == nullptr) {
          std::cerr << "error: assimp: " << importer.GetErrorString() << "\n";
          return 1;
        }
        row.timing.assimp.push_back(seconds);
        std::printf("%d,%zu,%d,assimp,%.6f\n", level, row.triangles, run, seconds);
      }
      std::fflush(stdout);
    }
    rows.push_back(std::move(row));
  }
  std::filesystem::remove_all(dir);

  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  std::printf(
      "\n| triangles | tilecast import s | M tri/s | assimp import s | M tri/s | speed-up | "
      "mesh B/tri | BVH build s | ns/tri | BVH B/tri | primary ray ns (%d threads) |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n",
      threads);
  std::FILE* csv = summary.empty() ? nullptr : std::fopen(summary.c_str(), "w");
  if (csv != nullptr) {
    std::fprintf(csv,
                 "triangles,import_s,assimp_import_s,bvh_build_s,bvh_bytes,mesh_bytes,"
                 "primary_ns_per_ray,threads,size\n");
  }
  for (const Row& row : rows) {
    const double ours = Median(row.timing.ours);
    const double build = Median(row.timing.build);
    const double tri = double(row.triangles);
    std::string assimp_cells = "- | - | -";
    if (!row.timing.assimp.empty()) {
      const double theirs = Median(row.timing.assimp);
      char cells[128];
      std::snprintf(cells, sizeof(cells), "%.3f | %.2f | **%.1fx**", theirs, tri / theirs / 1e6,
                    theirs / ours);
      assimp_cells = cells;
    }
    const double ray_ns = Median(row.timing.ray_ns);
    std::printf("| %zu | %.4f | %.1f | %s | %.1f | %.3f | %.0f | %.1f | %.1f |\n", row.triangles,
                ours, tri / ours / 1e6, assimp_cells.c_str(), double(row.timing.mesh_bytes) / tri,
                build, build / tri * 1e9, double(row.timing.bvh_bytes) / tri, ray_ns);
    if (csv != nullptr) {
      std::fprintf(csv, "%zu,%.6f,%.6f,%.6f,%zu,%zu,%.3f,%d,%d\n", row.triangles, ours,
                   row.timing.assimp.empty() ? -1.0 : Median(row.timing.assimp), build,
                   row.timing.bvh_bytes, row.timing.mesh_bytes, ray_ns, threads, size);
    }
  }
  if (csv != nullptr) std::fclose(csv);
  // With --no-assimp and one level: the generator's mesh, the file, the mesh read and the BVH.
  std::printf("\npeak RSS of this process: %.0f MiB\n", double(usage.ru_maxrss) / 1024.0);
  return 0;
}
