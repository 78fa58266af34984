// tilecast's PLY reader (worker/scene/ply_reader.h): the same mesh in each encoding and with the
// property types writers use gives the same MeshData, what it skips is skipped exactly, and a
// malformed file gets a message naming the header line, element or face, never a crash or an
// allocation its file does not back. Scenes that use a PLY file go through it (the last tests).
#include "worker/scene/ply_reader.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "tests/scene/scene_test_util.h"

namespace tilecast::testing {
namespace {

using scene_internal::ParsePly;

enum class Encoding { kAscii, kLittle, kBig };

// A PLY body writer: values go out as text or as binary in either byte order.
class PlyWriter {
 public:
  explicit PlyWriter(Encoding encoding) : encoding_(encoding) {}
  std::string Header(const std::string& elements) const {
    const char* format = encoding_ == Encoding::kAscii    ? "ascii"
                         : encoding_ == Encoding::kLittle ? "binary_little_endian"
                                                          : "binary_big_endian";
    return std::string("ply\nformat ") + format + " 1.0\ncomment written by ply_reader_test\n" +
           elements + "end_header\n";
  }
  template <typename T>
  PlyWriter& Put(T value) {
    if (encoding_ == Encoding::kAscii) {
      if constexpr (sizeof(T) == 1) {
        body_ += std::to_string(int(value));
      } else {
        std::ostringstream text;
        text.precision(17);
        text << value;
        body_ += text.str();
      }
      body_ += ' ';
      return *this;
    }
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    if ((encoding_ == Encoding::kBig) == (std::endian::native == std::endian::little)) {
      std::reverse(raw, raw + sizeof(T));
    }
    body_.append(raw, sizeof(T));
    return *this;
  }
  PlyWriter& EndLine() {
    if (encoding_ == Encoding::kAscii) body_ += '\n';
    return *this;
  }
  const std::string& body() const { return body_; }

 private:
  Encoding encoding_;
  std::string body_;
};

// A unit square as a quad and a triangle beside it, with normals, s/t coordinates, a colour, a
// list on each vertex, an unused element between the two and a face property before the list:
// what scanners and exporters write, in the types they write it.
std::string SquareAndTriangle(Encoding encoding) {
  PlyWriter w(encoding);
  const std::string header = w.Header(
      "element vertex 5\n"
      "property double x\nproperty double y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      "property list uchar int flags\n"
      "property float s\nproperty float t\n"
      "element edge 2\nproperty int vertex1\nproperty int vertex2\n"
      "element face 3\n"
      "property uchar intensity\n"
      "property list uchar uint vertex_indices\n");
  const double xy[5][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}, {2, 0.5}};
  for (int v = 0; v < 5; ++v) {
    w.Put(xy[v][0]).Put(xy[v][1]).Put(float(-2.5f));
    w.Put(0.0f).Put(0.0f).Put(1.0f);
    w.Put(uint8_t(200)).Put(uint8_t(10)).Put(uint8_t(v));
    w.Put(uint8_t(v % 3));  // A list of 0, 1 or 2 ints to skip.
    for (int k = 0; k < v % 3; ++k) w.Put(int32_t(-7 * k));
    w.Put(float(xy[v][0]) * 0.5f).Put(float(xy[v][1]) * 0.25f);
    w.EndLine();
  }
  w.Put(int32_t(0)).Put(int32_t(1)).EndLine().Put(int32_t(1)).Put(int32_t(2)).EndLine();
  w.Put(uint8_t(9)).Put(uint8_t(4)).Put(0u).Put(1u).Put(2u).Put(3u).EndLine();  // The quad.
  w.Put(uint8_t(9)).Put(uint8_t(2)).Put(1u).Put(4u).EndLine();  // A line: not a surface.
  w.Put(uint8_t(9)).Put(uint8_t(3)).Put(1u).Put(4u).Put(2u).EndLine();
  return header + w.body();
}

TEST(PlyReader, EachEncodingGivesTheSameMeshWithWhatItSkipsSkipped) {
  for (const Encoding encoding : {Encoding::kAscii, Encoding::kLittle, Encoding::kBig}) {
    SCOPED_TRACE(int(encoding));
    const absl::StatusOr<MeshData> mesh = ParsePly(SquareAndTriangle(encoding), "mesh \"s.ply\"");
    ASSERT_TRUE(mesh.ok()) << mesh.status();
    ASSERT_EQ(mesh->positions.size(), 5u);
    EXPECT_EQ(mesh->positions[2], glm::vec3(1, 1, -2.5f));
    EXPECT_EQ(mesh->positions[4], glm::vec3(2, 0.5f, -2.5f));
    ASSERT_EQ(mesh->normals.size(), 5u);
    EXPECT_EQ(mesh->normals[3], glm::vec3(0, 0, 1));
    ASSERT_EQ(mesh->uvs.size(), 5u);
    EXPECT_EQ(mesh->uvs[4], glm::vec2(1.0f, 0.125f));
    // The quad as a fan from its first corner, the line dropped, the triangle kept.
    const std::vector<std::array<uint32_t, 3>> expected = {{0, 1, 2}, {0, 2, 3}, {1, 4, 2}};
    EXPECT_EQ(mesh->triangles, expected);
  }
}

TEST(PlyReader, NormalsAndUvsOnlyWhenComplete) {
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nproperty float nx\nproperty float ny\nproperty float u\n"
      "property float texture_u\nproperty float texture_v\n"
      "element face 1\nproperty list uchar int vertex_index\nend_header\n"
      "0 0 0 1 0 9 0.5 0.25\n1 0 0 1 0 9 0.5 0.25\n0 1 0 1 0 9 0.5 0.25\n3 0 1 2\n";
  const absl::StatusOr<MeshData> mesh = ParsePly(ply, "mesh \"p.ply\"");
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_TRUE(mesh->normals.empty()) << "nx and ny without nz are not normals";
  ASSERT_EQ(mesh->uvs.size(), 3u) << "u without v is skipped; texture_u/texture_v is a pair";
  EXPECT_EQ(mesh->uvs[0], glm::vec2(0.5f, 0.25f));
  EXPECT_EQ(mesh->triangles.size(), 1u);
}

TEST(PlyReader, AnElementWithoutPropertiesHoldsNoBytesHoweverManyItCounts) {
  PlyWriter w(Encoding::kLittle);
  const std::string header = w.Header(
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element nothing 1000000000000000000\n"
      "element face 1\nproperty list uchar int vertex_indices\n");
  for (const float coordinate : {0, 0, 0, 1, 0, 0, 0, 1, 0}) w.Put(coordinate);
  w.Put(uint8_t(3)).Put(int32_t(0)).Put(int32_t(1)).Put(int32_t(2));
  const std::string ply = header + w.body();
  const absl::StatusOr<MeshData> mesh = ParsePly(ply, "mesh \"n.ply\"");
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ(mesh->positions[1], glm::vec3(1, 0, 0));
  EXPECT_EQ(mesh->triangles.size(), 1u);
}

struct BadFile {
  std::string what;
  std::string ply;
  std::string message;
};

std::vector<BadFile> BadFiles() {
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  const std::string faces = "element face 1\nproperty list uchar int vertex_indices\n";
  std::string truncated_face = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n" + xyz +
                               "element face 2\nproperty list uchar int vertex_indices\n"
                               "end_header\n";
  truncated_face += std::string(36, '\0');                           // Three vertices at 0.
  truncated_face += std::string("\x03", 1) + std::string(12, '\0');  // Face 0: 0 0 0.
  truncated_face += std::string("\x03", 1) + std::string(5, '\0');   // Face 1: ends early.
  return {
      {"not a PLY file", "solid cube\nfacet\n", "PLY header line 1: a PLY file starts with"},
      {"no end_header", "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz,
       "PLY header has no end_header line in its first 1 MiB"},
      {"unknown format", "ply\nformat binary_middle_endian 1.0\nend_header\n",
       "PLY header line 2: unknown format \"binary_middle_endian\""},
      {"unknown type",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty half y\n",
       "PLY header line 5: unknown type \"half\""},
      {"a float list count",
       "ply\nformat ascii 1.0\nelement face 1\nproperty list float int vertex_indices\n",
       "PLY header line 4: a list's count must be an integer"},
      {"a count that is not a number", "ply\nformat ascii 1.0\nelement vertex many\n",
       "PLY header line 3: expected \"element <name> <count>\""},
      {"no z",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n" + faces +
           "end_header\n",
       "PLY header declares no vertex property \"z\" (positions need x, y, z)"},
      {"no faces", "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz + "end_header\n0 0 0\n",
       "has no face element with a vertex_indices list"},
      {"more vertices than the file holds",
       "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n" + xyz + faces +
           "end_header\n" + std::string(100, '\0'),
       "PLY header line 3 declares 4000000000 vertex elements, more than the 100 bytes after it "
       "hold"},
      {"a face cut short", truncated_face, "face 1 of 2 is cut short: the file ends inside it"},
      {"an index out of range",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz + faces +
           "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
       "triangle 0 uses vertex index 7, out of range for 3 vertices"},
      {"a negative index",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz + faces +
           "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n",
       "face 0 uses vertex index -1, not an index"},
      {"text where a number belongs",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz + faces +
           "end_header\n0 0 0\n1 0 0\n0 one 0\n3 0 1 2\n",
       "vertex 2 of 3 is missing or not a number"},
      {"only lines",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz + faces +
           "end_header\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n",
       "contains no triangle meshes"},
  };
}

TEST(PlyReader, MalformedFilesAreRefusedNamingWhatIsWrong) {
  for (const BadFile& bad : BadFiles()) {
    SCOPED_TRACE(bad.what);
    const absl::StatusOr<MeshData> mesh = ParsePly(bad.ply, "mesh \"bad.ply\"");
    ASSERT_FALSE(mesh.ok());
    EXPECT_TRUE(HasError(mesh.status(), absl::StatusCode::kInvalidArgument,
                         "mesh \"bad.ply\": ", bad.message));
  }
}

TEST(PlyReader, EveryPrefixOfAGoodBinaryFileIsRefusedOrReadWithoutCrashing) {
  const std::string whole = SquareAndTriangle(Encoding::kLittle);
  for (size_t size = 0; size < whole.size(); ++size) {
    const absl::StatusOr<MeshData> mesh = ParsePly(whole.substr(0, size), "mesh \"cut.ply\"");
    EXPECT_FALSE(mesh.ok()) << "a file cut at byte " << size << " of " << whole.size();
  }
}

// Through the scene loader: a scene's binary PLY mesh is the reader's, and its errors reach the
// user naming the file.
TEST(PlyReader, AScenesBinaryPlyMeshIsTheReadersAndItsErrorsNameTheFile) {
  TempDir dir;
  dir.Write("square.ply", SquareAndTriangle(Encoding::kBig));
  json scene = MinimalScene();
  scene["objects"] = {json{{"type", "mesh"}, {"file", "square.ply"}, {"material", "white"}}};
  const absl::StatusOr<SceneDesc> loaded = Parse(scene, dir.path());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  ASSERT_EQ(loaded->meshes.size(), 1u);
  EXPECT_EQ(loaded->meshes[0]->triangles.size(), 3u);
  EXPECT_EQ(loaded->meshes[0]->name, "square.ply");

  dir.Write("square.ply", "ply\nformat ascii 1.0\nelement vertex 3\nend_header\n");
  EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                       "mesh \"square.ply\": ", "PLY header declares no vertex property \"x\""));
}

}  // namespace
}  // namespace tilecast::testing
