// One test (at least) per validation rule of docs/scene-format.md: each checks the status code
// and that the message starts with the JSON path of the offending field.
#include <gtest/gtest.h>

#include <string>

#include "scene_test_util.h"

namespace tilecast::testing {
namespace {

json PointLight() { return json{{"type", "point"}, {"position", {0, 5, 0}}}; }
json SpotLight() {
  return json{{"type", "spot"}, {"position", {0, 5, 0}}, {"direction", {0, -1, 0}}};
}
json AreaLight() {
  return json{
      {"type", "area"}, {"corner", {0, 5, 0}}, {"edge_u", {1, 0, 0}}, {"edge_v", {0, 0, 1}}};
}
json InlineTriangle() {
  return json{{"type", "mesh"},
              {"positions", {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}},
              {"triangles", {{0, 1, 2}}},
              {"material", "white"}};
}

TEST(SceneValidation, MinimalSceneIsValid) { EXPECT_TRUE(Parse(MinimalScene()).ok()); }

TEST(SceneValidation, UnknownTopLevelKeySuggestsTheClosestKey) {
  json scene = MinimalScene();
  scene["camra"] = json::object();
  EXPECT_TRUE(IsInvalidAt(scene, "camra: ", "did you mean \"camera\""));
}

TEST(SceneValidation, UnknownKeysAreRejectedAtEveryLevel) {
  json scene = MinimalScene();
  scene["camera"]["vfov"] = 40;
  EXPECT_TRUE(IsInvalidAt(scene, "camera.vfov: ", "unknown key"));

  scene = MinimalScene();
  scene["materials"]["white"]["difuse"] = 0.5;
  EXPECT_TRUE(IsInvalidAt(scene, "materials.white.difuse: ", "did you mean \"diffuse\""));

  scene = MinimalScene();
  scene["image"] = {{"width", 10}, {"depth", 3}};
  EXPECT_TRUE(IsInvalidAt(scene, "image.depth: "));

  scene = MinimalScene();
  json sphere = Sphere();
  sphere["transform"] = {{"translate", {1, 0, 0}}, {"rotation", {{"axis", {0, 1, 0}}}}};
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].transform.rotation: ", "did you mean \"rotate\""));
}

TEST(SceneValidation, KeysOfAnotherLightTypeAreUnknown) {
  json scene = MinimalScene();
  json light = PointLight();
  light["direction"] = {0, -1, 0};
  scene["lights"] = {light};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].direction: ", "unknown key"));
}

TEST(SceneValidation, KeysOfAnotherObjectTypeAreUnknown) {
  json scene = MinimalScene();
  json sphere = Sphere();
  sphere["children"] = json::array();
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].children: ", "unknown key"));
}

TEST(SceneValidation, WrongTypes) {
  json scene = MinimalScene();
  scene["camera"]["eye"] = "here";
  EXPECT_TRUE(IsInvalidAt(scene, "camera.eye: ", "must be an array of 3 numbers, not a string"));

  scene = MinimalScene();
  scene["camera"]["eye"] = {1, 2};
  EXPECT_TRUE(IsInvalidAt(scene, "camera.eye: ", "not of 2"));

  scene = MinimalScene();
  scene["image"] = {{"width", "640"}};
  EXPECT_TRUE(IsInvalidAt(scene, "image.width: ", "integer"));

  scene = MinimalScene();
  scene["lights"] = {PointLight()};
  scene["lights"][0]["casts_shadows"] = 1;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].casts_shadows: ", "true or false"));

  scene = MinimalScene();
  scene["objects"] = json::object();
  EXPECT_TRUE(IsInvalidAt(scene, "objects: ", "must be an array"));

  scene = MinimalScene();
  scene["materials"] = json::array();
  EXPECT_TRUE(IsInvalidAt(scene, "materials: ", "must be an object"));

  scene = MinimalScene();
  scene["objects"] = {42};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0]: ", "must be an object"));

  scene = MinimalScene();
  scene["objects"] = {Sphere()};
  scene["objects"][0]["type"] = 7;
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].type: ", "must be a string"));
}

TEST(SceneValidation, RootMustBeAnObject) {
  EXPECT_TRUE(HasError(ParseScene("[1, 2]", ".").status(), absl::StatusCode::kInvalidArgument,
                       "scene: ", "must be an object"));
}

TEST(SceneValidation, IntegersMayBeWrittenAsIntegralFloats) {
  json scene = MinimalScene();
  scene["image"] = {{"width", 640.0}};
  EXPECT_TRUE(Parse(scene).ok());
  scene["image"] = {{"width", 640.5}};
  EXPECT_TRUE(IsInvalidAt(scene, "image.width: ", "integer"));
}

TEST(SceneValidation, MissingRequiredFields) {
  json scene = MinimalScene();
  scene.erase("camera");
  EXPECT_TRUE(IsInvalidAt(scene, "camera: ", "missing required field"));

  scene = MinimalScene();
  scene["camera"].erase("look_at");
  EXPECT_TRUE(IsInvalidAt(scene, "camera.look_at: ", "missing required field"));

  scene = MinimalScene();
  json sphere = Sphere();
  sphere.erase("radius");
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].radius: ", "missing required field"));

  scene = MinimalScene();
  sphere = Sphere();
  sphere.erase("type");
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].type: ", "missing required field"));

  scene = MinimalScene();
  sphere = Sphere();
  sphere.erase("material");
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].material: ", "missing required field"));

  scene = MinimalScene();
  scene["lights"] = {json{{"type", "point"}}};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].position: ", "missing required field"));

  scene = MinimalScene();
  scene["objects"] = {json{{"type", "group"}}};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].children: ", "missing required field"));
}

TEST(SceneValidation, InfiniteNumbersAreRejectedWithTheirPath) {
  // JSON has no NaN; a literal too large for a double is the way to smuggle in an infinity.
  const std::string vfov =
      R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "vfov_deg": 1e999}})";
  EXPECT_TRUE(HasError(ParseScene(vfov, ".").status(), absl::StatusCode::kInvalidArgument,
                       "camera.vfov_deg: ", "1e999"));
  const std::string center = R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0]},
      "materials": {"white": {}},
      "objects": [{"type": "sphere", "center": [0, -1e999, 0], "radius": 1, "material": "white"}]})";
  EXPECT_TRUE(HasError(ParseScene(center, ".").status(), absl::StatusCode::kInvalidArgument,
                       "objects[0].center[1]: ", "out of range"));
}

TEST(SceneValidation, ValuesTooLargeForAFloatAreRejected) {
  json scene = MinimalScene();
  scene["lights"] = {PointLight()};
  scene["lights"][0]["intensity"] = 1e300;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].intensity: ", "too large"));
}

TEST(SceneValidation, RadiusMustBePositive) {
  for (const double radius : {0.0, -1.0}) {
    json scene = MinimalScene();
    scene["objects"] = {Sphere({0, 0, 0}, radius)};
    EXPECT_TRUE(IsInvalidAt(scene, "objects[0].radius: ", "must be > 0"));
  }
}

TEST(SceneValidation, VerticalFieldOfViewMustBeInsideZeroTo180) {
  for (const double vfov : {0.0, 180.0, -10.0, 200.0}) {
    json scene = MinimalScene();
    scene["camera"]["vfov_deg"] = vfov;
    EXPECT_TRUE(IsInvalidAt(scene, "camera.vfov_deg: ", "(0, 180)")) << vfov;
  }
  json scene = MinimalScene();
  scene["camera"]["vfov_deg"] = 179.9;
  EXPECT_TRUE(Parse(scene).ok());
}

TEST(SceneValidation, EyeMustDifferFromLookAt) {
  json scene = MinimalScene();
  scene["camera"]["look_at"] = {0, 0, 5};
  EXPECT_TRUE(IsInvalidAt(scene, "camera.look_at: ", "must differ from eye"));
}

TEST(SceneValidation, UpMustNotBeParallelToTheViewDirection) {
  json scene = MinimalScene();
  scene["camera"]["up"] = {0, 0, -2};
  EXPECT_TRUE(IsInvalidAt(scene, "camera.up: ", "parallel"));
  scene["camera"]["up"] = {0, 0, 0};
  EXPECT_TRUE(IsInvalidAt(scene, "camera.up: ", "zero-length"));
}

TEST(SceneValidation, DirectionsMustNotBeZeroLength) {
  json scene = MinimalScene();
  scene["lights"] = {json{{"type", "directional"}, {"direction", {0, 0, 0}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].direction: ", "zero-length"));

  scene = MinimalScene();
  scene["lights"] = {SpotLight()};
  scene["lights"][0]["direction"] = {0, 0, 0};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].direction: ", "zero-length"));

  scene = MinimalScene();
  json sphere = Sphere();
  sphere["transform"] = {{"rotate", {{"axis", {0, 0, 0}}, {"degrees", 10}}}};
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].transform.rotate.axis: ", "zero-length"));
}

TEST(SceneValidation, ColoursMustNotBeNegative) {
  json scene = MinimalScene();
  scene["materials"]["white"]["diffuse"] = {0.5, -0.1, 0.5};
  EXPECT_TRUE(IsInvalidAt(scene, "materials.white.diffuse[1]: ", ">= 0"));

  scene = MinimalScene();
  scene["background"] = -1;
  EXPECT_TRUE(IsInvalidAt(scene, "background: ", ">= 0"));

  scene = MinimalScene();
  scene["lights"] = {PointLight()};
  scene["lights"][0]["color"] = {1, 1, -1};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].color[2]: ", ">= 0"));

  scene = MinimalScene();
  scene["ambient"] = {0.1, 0.1};
  EXPECT_TRUE(IsInvalidAt(scene, "ambient: ", "[r, g, b]"));
}

TEST(SceneValidation, IntensityMustNotBeNegative) {
  json scene = MinimalScene();
  scene["lights"] = {PointLight()};
  scene["lights"][0]["intensity"] = -2;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].intensity: ", ">= 0"));
}

TEST(SceneValidation, MaterialScalarRanges) {
  json scene = MinimalScene();
  scene["materials"]["glass"] = {{"transparency", 1}, {"ior", 0}};
  EXPECT_TRUE(IsInvalidAt(scene, "materials.glass.ior: ", "> 0"));
  scene["materials"]["glass"]["ior"] = -1.5;
  EXPECT_TRUE(IsInvalidAt(scene, "materials.glass.ior: ", "> 0"));

  scene = MinimalScene();
  scene["materials"]["white"]["shininess"] = -1;
  EXPECT_TRUE(IsInvalidAt(scene, "materials.white.shininess: ", ">= 0"));

  scene = MinimalScene();
  scene["materials"]["white"]["reflectivity"] = 1.5;
  EXPECT_TRUE(IsInvalidAt(scene, "materials.white.reflectivity: ", "[0, 1]"));

  scene = MinimalScene();
  scene["materials"]["white"]["diffuse"] = {0.5, 1.2, 0.5};  // A reflectance: rho / pi.
  EXPECT_TRUE(IsInvalidAt(scene, "materials.white.diffuse: ", "[0, 1]"));

  scene = MinimalScene();
  scene["materials"]["white"]["transparency"] = {0, 2, 0};
  EXPECT_TRUE(IsInvalidAt(scene, "materials.white.transparency: ", "[0, 1]"));
}

TEST(SceneValidation, MaterialNamesMustBeNonEmptyWithoutColons) {
  json scene = MinimalScene();
  scene["materials"]["a.obj:x"] = json::object();
  EXPECT_TRUE(IsInvalidAt(scene, "materials.a.obj:x: ", "':'"));
  scene = MinimalScene();
  scene["materials"][""] = json::object();
  EXPECT_TRUE(IsInvalidAt(scene, "materials.: ", "empty"));
}

TEST(SceneValidation, SpotAngles) {
  json scene = MinimalScene();
  scene["lights"] = {SpotLight()};
  scene["lights"][0]["inner_angle_deg"] = 40;
  scene["lights"][0]["outer_angle_deg"] = 30;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].inner_angle_deg: ", "<= outer_angle_deg"));

  scene["lights"][0]["inner_angle_deg"] = 10;
  scene["lights"][0]["outer_angle_deg"] = 90;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].outer_angle_deg: ", "(0, 90)"));

  scene["lights"][0]["outer_angle_deg"] = 0;
  scene["lights"][0]["inner_angle_deg"] = 0;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].outer_angle_deg: ", "(0, 90)"));

  scene["lights"][0]["outer_angle_deg"] = 30;
  scene["lights"][0]["inner_angle_deg"] = -1;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].inner_angle_deg: ", ">= 0"));

  scene["lights"][0]["inner_angle_deg"] = 30;  // A hard-edged cone is fine.
  EXPECT_TRUE(Parse(scene).ok());
}

TEST(SceneValidation, AreaLightEdges) {
  json scene = MinimalScene();
  scene["lights"] = {AreaLight()};
  scene["lights"][0]["edge_v"] = {-2, 0, 0};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].edge_v: ", "parallel"));
  scene["lights"][0]["edge_u"] = {0, 0, 0};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].edge_u: ", "zero-length"));
  scene["lights"][0]["edge_u"] = {1, 0, 0};
  scene["lights"][0]["edge_v"] = {0, 0, 0};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].edge_v: ", "zero-length"));
}

TEST(SceneValidation, AreaLightSamples) {
  json scene = MinimalScene();
  scene["lights"] = {AreaLight()};
  scene["lights"][0]["samples"] = 0;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].samples: ", "[1, 4096]"));
  scene["lights"][0]["samples"] = 5000;
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].samples: ", "[1, 4096]"));
}

TEST(SceneValidation, UnknownMaterialName) {
  json scene = MinimalScene();
  json sphere = Sphere();
  sphere["material"] = "whte";
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].material: ", "unknown material \"whte\""));
}

TEST(SceneValidation, UnknownTypes) {
  json scene = MinimalScene();
  scene["objects"] = {json{{"type", "spher"}}};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].type: ", "did you mean \"sphere\""));

  scene = MinimalScene();
  scene["lights"] = {json{{"type", "laser"}}};
  EXPECT_TRUE(IsInvalidAt(scene, "lights[0].type: ", "unknown light type"));

  scene = MinimalScene();
  scene["accel"] = {{"build_quality", "ultra"}};
  EXPECT_TRUE(IsInvalidAt(scene, "accel.build_quality: ", "unknown build quality"));
}

TEST(SceneValidation, ImageSize) {
  for (const char* side : {"width", "height"}) {
    for (const int size : {0, -5, 65537}) {
      json scene = MinimalScene();
      scene["image"] = {{side, size}};
      EXPECT_TRUE(IsInvalidAt(scene, std::string("image.") + side + ": ", "[1, 65536]"));
    }
  }
  json scene = MinimalScene();
  scene["image"] = {{"width", 65536}, {"height", 1}};
  EXPECT_TRUE(Parse(scene).ok());
}

TEST(SceneValidation, RenderRanges) {
  json scene = MinimalScene();
  scene["render"] = {{"spp", 0}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.spp: ", "[1, 65536]"));
  scene["render"] = {{"spp", 70000}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.spp: "));
  scene["render"] = {{"max_depth", -1}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.max_depth: ", "[0, 64]"));
  scene["render"] = {{"max_depth", 65}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.max_depth: "));
  scene["render"] = {{"max_depth", 0}, {"spp", 1}};
  EXPECT_TRUE(Parse(scene).ok());
}

// render.filter is strict like the rest: each error names its JSON path.
TEST(SceneValidation, RenderFilter) {
  json scene = MinimalScene();
  scene["render"] = {{"filter", "gausian"}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter: ", "(did you mean \"gaussian\"?)"));
  scene["render"] = {{"filter", 3}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter: ", "box, tent, gaussian, mitchell, lanczos"));
  scene["render"] = {{"filter", {{"radius", 1}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.type: ", "missing required field"));
  scene["render"] = {{"filter", {{"type", "sinc"}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.type: ", "unknown filter \"sinc\""));
  scene["render"] = {{"filter", {{"type", "tent"}, {"raduis", 1}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.raduis: ", "(did you mean \"radius\"?)"));
  scene["render"] = {{"filter", {{"type", "mitchell"}, {"sigma", 0.5}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.sigma: ", "only for type \"gaussian\""));
  scene["render"] = {{"filter", {{"type", "gaussian"}, {"b", 0.5}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.b: ", "only for type \"mitchell\""));
  scene["render"] = {{"filter", {{"type", "lanczos"}, {"c", 0.5}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.c: ", "only for type \"mitchell\""));
  scene["render"] = {{"filter", {{"type", "tent"}, {"radius", 9}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.radius: ", "(0, 8] pixels, got 9"));
  scene["render"] = {{"filter", {{"type", "gaussian"}, {"sigma", -1}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.sigma: ", "got -1"));
  scene["render"] = {{"filter", {{"type", "mitchell"}, {"b", 2}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.b: ", "[0, 1]"));
  scene["render"] = {{"filter", {{"type", "mitchell"}, {"radius", "wide"}}}};
  EXPECT_TRUE(IsInvalidAt(scene, "render.filter.radius: ", "number"));
}

TEST(SceneValidation, EmptyGroupChildrenAreFine) {
  json scene = MinimalScene();
  scene["objects"] = {json{{"type", "group"}, {"children", json::array()}}};
  const absl::StatusOr<SceneDesc> parsed = Parse(scene);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_TRUE(parsed->spheres.empty());
}

TEST(SceneValidation, SphereUnderNonUniformScaleIsRejectedNamingTheSphere) {
  json scene = MinimalScene();
  scene["objects"] = {
      Sphere(), Sphere(),
      json{{"type", "group"}, {"transform", {{"scale", {1, 2, 1}}}}, {"children", {Sphere()}}}};
  EXPECT_TRUE(
      IsInvalidAt(scene, "objects[2].children[0]: ", "a sphere needs a uniform-scale transform"));
}

TEST(SceneValidation, SphereUnderShearIsRejected) {
  json scene = MinimalScene();
  json sphere = Sphere();
  sphere["transform"] = {{"matrix", {1, 0.5, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}};
  scene["objects"] = {sphere};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0]: ", "uniform-scale"));
}

TEST(SceneValidation, TransformRules) {
  const auto with_transform = [](json transform) {
    json scene = MinimalScene();
    scene["objects"] = {
        json{{"type", "group"}, {"transform", transform}, {"children", json::array()}}};
    return scene;
  };
  EXPECT_TRUE(IsInvalidAt(with_transform({{"matrix", json::array({1, 0, 0})}}),
                          "objects[0].transform.matrix: ", "16 numbers"));
  EXPECT_TRUE(
      IsInvalidAt(with_transform({{"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1}}}),
                  "objects[0].transform.matrix: ", "last row"));
  EXPECT_TRUE(
      IsInvalidAt(with_transform({{"matrix", {1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}}),
                  "objects[0].transform.matrix: ", "singular"));
  EXPECT_TRUE(
      IsInvalidAt(with_transform({{"matrix", {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}},
                                  {"translate", {1, 2, 3}}}),
                  "objects[0].transform.matrix: ", "not both"));
  EXPECT_TRUE(
      IsInvalidAt(with_transform({{"scale", {1, 0, 1}}}), "objects[0].transform.scale: ", "zero"));
  EXPECT_TRUE(IsInvalidAt(with_transform({{"scale", "big"}}), "objects[0].transform.scale: "));
  EXPECT_TRUE(IsInvalidAt(with_transform({{"rotate", {{"axis", {0, 1, 0}}}}}),
                          "objects[0].transform.rotate.degrees: ", "missing"));
  EXPECT_TRUE(
      IsInvalidAt(with_transform(json::array()), "objects[0].transform: ", "must be an object"));
}

TEST(SceneValidation, MeshNeedsExactlyOneSource) {
  json scene = MinimalScene();
  json mesh = InlineTriangle();
  mesh["file"] = "x.obj";
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].file: ", "not both"));

  scene["objects"] = {json{{"type", "mesh"}, {"material", "white"}}};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].file: ", "missing required field"));

  mesh = InlineTriangle();
  mesh.erase("triangles");
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].triangles: ", "missing required field"));
}

TEST(SceneValidation, InlineMeshMaterialIsRequired) {
  json scene = MinimalScene();
  json mesh = InlineTriangle();
  mesh.erase("material");
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].material: ", "missing required field"));
}

TEST(SceneValidation, InlineMeshIndexOutOfRange) {
  json scene = MinimalScene();
  json mesh = InlineTriangle();
  mesh["triangles"] = {{0, 1, 2}, {0, 2, 3}};
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].triangles[1][2]: ", "out of range"));
  mesh["triangles"] = {{0, 1, -1}};
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].triangles[0][2]: "));
}

TEST(SceneValidation, InlineMeshHugeOrInfiniteCoordinatesAreCounted) {
  // 1e300 overflows a float, 2e18 is beyond the 1e18 bound; both count as bad.
  json scene = MinimalScene();
  json mesh = InlineTriangle();
  mesh["positions"] = {{0, 0, 0}, {1e300, 0, 0}, {0, 2e18, 0}};
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(
      scene, "objects[0].positions: ", "2 vertex coordinates are NaN, Inf or larger than 1e18"));
}

TEST(SceneValidation, InlineMeshNormals) {
  json scene = MinimalScene();
  json mesh = InlineTriangle();
  mesh["normals"] = {{0, 0, 1}, {0, 0, 1}};
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].normals: ", "one per position"));
  mesh["normals"] = {{0, 0, 1}, {0, 0, 0}, {0, 0, 1}};
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].normals[1]: ", "zero-length"));
}

TEST(SceneValidation, EmptyInlineMeshIsRejected) {
  json scene = MinimalScene();
  json mesh = InlineTriangle();
  mesh["triangles"] = json::array();
  scene["objects"] = {mesh};
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].triangles: ", "non-empty"));
}

TEST(SceneValidation, MalformedJsonReportsLineAndColumn) {
  const std::string text = "{\n  \"camera\": {\n    \"eye\": [0, 0, 5],,\n  }\n}";
  const absl::Status status = ParseScene(text, ".").status();
  EXPECT_TRUE(HasError(status, absl::StatusCode::kInvalidArgument, "JSON syntax error at line 3"))
      << status;
  EXPECT_TRUE(absl::StrContains(status.message(), "column"));
}

TEST(SceneValidation, DuplicateKeysAreRejected) {
  const std::string text =
      R"({"camera": {"eye": [0, 0, 5], "look_at": [0, 0, 0], "eye": [1, 1, 1]}})";
  EXPECT_TRUE(HasError(ParseScene(text, ".").status(), absl::StatusCode::kInvalidArgument,
                       "camera.eye: ", "duplicate key"));
}

TEST(SceneValidation, GroupsNestingTooDeeplyAreRejected) {
  json objects = json::array();
  for (int i = 0; i < 150; ++i) {
    objects = json::array({json{{"type", "group"}, {"children", objects}}});
  }
  json scene = MinimalScene();
  scene["objects"] = objects;
  EXPECT_TRUE(IsInvalidAt(scene, "objects[0].children[0]", "nest deeper"));
}

TEST(SceneValidation, GarbageInputNeverCrashes) {
  for (const std::string& text :
       {std::string(""), std::string("{"), std::string("null"), std::string("\"camera\""),
        std::string("{\"camera\": null}"), std::string("\xff\xfe{}"),
        std::string("{\"objects\": [[[[[[[[]]]]]]]]}"), std::string(10000, '['),
        std::string("{\"camera\": {\"eye\": [1e308, 0, 0], \"look_at\": [-1e308, 0, 0]}}")}) {
    const absl::StatusOr<SceneDesc> parsed = ParseScene(text, ".");
    EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument) << text.substr(0, 40);
  }
}

TEST(SceneValidation, MissingSceneFileIsNotFound) {
  TempDir dir;
  EXPECT_TRUE(HasError(LoadSceneFile(dir.path() / "nope.json").status(),
                       absl::StatusCode::kNotFound, "scene file not found"));
}

TEST(SceneValidation, MissingMeshFileIsNotFoundWithTheResolvedPath) {
  TempDir dir;
  json scene = MinimalScene();
  scene["objects"] = {json{{"type", "mesh"}, {"file", "meshes/x.obj"}, {"material", "white"}}};
  dir.Write("scene.json", scene.dump());
  const absl::Status status = LoadSceneFile(dir.path() / "scene.json").status();
  const std::string resolved = (dir.path() / "meshes" / "x.obj").string();
  EXPECT_TRUE(HasError(status, absl::StatusCode::kNotFound,
                       "mesh \"meshes/x.obj\": file not found (resolved to " + resolved + ")"));
}

TEST(SceneValidation, UnknownMeshFormatNamesTheFile) {
  TempDir dir;
  dir.Write("model.xyz123", "not a mesh");
  json scene = MinimalScene();
  scene["objects"] = {json{{"type", "mesh"}, {"file", "model.xyz123"}, {"material", "white"}}};
  EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                       "mesh \"model.xyz123\": ", "unknown mesh format"));
}

// A file whose contents are not its extension's format is refused before assimp guesses
// another format for it (one of its importers reads past the end of this very input,
// tests/fuzz/regressions/mesh_glb).
TEST(SceneValidation, MeshContentsOfAnotherFormatAreRefusedNamingTheFile) {
  TempDir dir;
  dir.Write("model.glb", "indexarrayn ");
  dir.Write("model.gltf", "solid cube\nendsolid cube\n");
  for (const std::string file : {"model.glb", "model.gltf"}) {
    json scene = MinimalScene();
    scene["objects"] = {json{{"type", "mesh"}, {"file", file}, {"material", "white"}}};
    const std::string format = file.substr(file.find('.') + 1);
    EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                         "mesh \"" + file + "\": is not a " + format + " file"))
        << file;
  }
}

TEST(SceneValidation, UnparsableMeshFileNamesTheFile) {
  TempDir dir;
  dir.Write("broken.ply", "ply\nformat ascii 1.0\nelement vertex 3\nend_header\nzzz\n");
  json scene = MinimalScene();
  scene["objects"] = {json{{"type", "mesh"}, {"file", "broken.ply"}, {"material", "white"}}};
  EXPECT_TRUE(HasError(Parse(scene, dir.path()).status(), absl::StatusCode::kInvalidArgument,
                       "mesh \"broken.ply\": "));
}

// CheckSceneFile (what a client runs before uploading) checks what LoadSceneFile checks except a
// mesh file's contents: the same messages for fields and for files not found, and no import.
TEST(SceneValidation, CheckSceneFileFindsMeshFilesButLeavesTheirContentsToTheLoader) {
  TempDir dir;
  dir.Write("broken.obj", "this is not an OBJ file\n");
  json scene = MinimalScene();
  scene["image"] = {{"width", 40}, {"height", 30}};
  // Without `material`: whether the file has materials of its own is only known by reading it.
  scene["objects"] = {json{{"type", "mesh"}, {"file", "broken.obj"}}};
  const std::filesystem::path scene_file = dir.Write("scene.json", scene.dump());
  EXPECT_TRUE(HasError(LoadSceneFile(scene_file).status(), absl::StatusCode::kInvalidArgument,
                       "mesh \"broken.obj\": cannot be read"));
  const absl::StatusOr<RenderDefaults> checked = CheckSceneFile(scene_file);
  ASSERT_TRUE(checked.ok()) << checked.status();
  EXPECT_EQ(checked->width, 40);
  EXPECT_EQ(checked->height, 30);

  const auto same_error = [&](const json& bad, absl::StatusCode code, const std::string& prefix) {
    const std::filesystem::path file = dir.Write("bad.json", bad.dump());
    const absl::Status loaded = LoadSceneFile(file).status();
    const absl::Status found = CheckSceneFile(file).status();
    EXPECT_TRUE(HasError(found, code, prefix)) << bad.dump();
    EXPECT_EQ(found, loaded) << bad.dump();
  };
  json missing = scene;
  missing["objects"][0]["file"] = "meshes/none.obj";
  same_error(missing, absl::StatusCode::kNotFound, "mesh \"meshes/none.obj\": file not found");
  json outside = scene;
  outside["objects"][0]["file"] = "../outside.obj";
  same_error(outside, absl::StatusCode::kInvalidArgument, "objects[0].file");
  json bad_field = scene;
  bad_field["objects"].insert(bad_field["objects"].begin(), Sphere({0, 0, 0}, -1.0));
  same_error(bad_field, absl::StatusCode::kInvalidArgument, "objects[0].radius");
  json bad_crease = scene;
  bad_crease["objects"][0]["normals"] = "smooth";
  bad_crease["objects"][0]["crease_angle_deg"] = 270;
  same_error(bad_crease, absl::StatusCode::kInvalidArgument, "objects[0].crease_angle_deg");
}

// An MTL's Kd is the same reflectance as `diffuse`: above 1 is refused, naming file and material.
TEST(SceneValidation, MtlDiffuseAboveOneIsRefused) {
  TempDir dir;
  dir.Write("bright.mtl", "newmtl glow\nKd 1.5 0.2 0.2\n");
  dir.Write("bright.obj", "mtllib bright.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl glow\nf 1 2 3\n");
  json scene = MinimalScene();
  scene["objects"] = {json{{"type", "mesh"}, {"file", "bright.obj"}}};
  const absl::Status status = Parse(scene, dir.path()).status();
  EXPECT_TRUE(HasError(status, absl::StatusCode::kInvalidArgument, "mesh \"bright.obj\": ",
                       "material \"bright.obj:glow\": diffuse (Kd) must be in [0, 1]"))
      << status;
}

}  // namespace
}  // namespace tilecast::testing
