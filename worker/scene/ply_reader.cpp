#include "worker/scene/ply_reader.h"

#include <array>
#include <bit>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "worker/scene/mesh_validation.h"

namespace tilecast::scene_internal {
namespace {

enum class Encoding { kAscii, kLittleEndian, kBigEndian };

enum class ScalarType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<ScalarType> ParseScalarType(absl::string_view name) {
  // Both the original names and the sized ones of later writers (rply, Blender, Open3D).
  if (name == "char" || name == "int8") return ScalarType::kInt8;
  if (name == "uchar" || name == "uint8") return ScalarType::kUint8;
  if (name == "short" || name == "int16") return ScalarType::kInt16;
  if (name == "ushort" || name == "uint16") return ScalarType::kUint16;
  if (name == "int" || name == "int32") return ScalarType::kInt32;
  if (name == "uint" || name == "uint32") return ScalarType::kUint32;
  if (name == "float" || name == "float32") return ScalarType::kFloat32;
  if (name == "double" || name == "float64") return ScalarType::kFloat64;
  return std::nullopt;
}

size_t SizeOf(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUint8:
      return 1;
    case ScalarType::kInt16:
    case ScalarType::kUint16:
      return 2;
    case ScalarType::kInt32:
    case ScalarType::kUint32:
    case ScalarType::kFloat32:
      return 4;
    case ScalarType::kFloat64:
      return 8;
  }
  return 0;
}

bool IsInteger(ScalarType type) {
  return type != ScalarType::kFloat32 && type != ScalarType::kFloat64;
}

struct Property {
  std::string name;
  ScalarType type = ScalarType::kFloat32;
  bool is_list = false;
  ScalarType count_type = ScalarType::kUint8;  // Lists only.
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
  int header_line = 0;
  // Binary: the bytes of one element when it has no lists, else 0.
  size_t fixed_size = 0;
  // Binary: the fewest bytes one element can take (lists empty), to bound `count` by the file.
  size_t min_size = 0;
};

struct Header {
  Encoding encoding = Encoding::kAscii;
  std::vector<Element> elements;
  size_t body_offset = 0;  // First byte after the end_header line.
};

absl::StatusOr<Header> ParseHeader(std::string_view bytes, absl::string_view subject) {
  const auto error = [&](int line, absl::string_view what) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": PLY header line ", line, ": ", what));
  };
  // The header is text and ends with an "end_header" line; a file that never says so is not
  // read further than this (it used to make assimp loop forever).
  constexpr size_t kMaxHeader = size_t(1) << 20;
  Header header;
  size_t position = 0;
  int line_number = 0;
  bool format_seen = false;
  bool ended = false;
  while (position < bytes.size() && position < kMaxHeader) {
    size_t end = bytes.find('\n', position);
    if (end == std::string_view::npos) end = bytes.size();
    absl::string_view line(bytes.data() + position, end - position);
    position = std::min(bytes.size(), end + 1);
    ++line_number;
    line = absl::StripAsciiWhitespace(line);  // Also a '\r' of CRLF files.
    if (line_number == 1) {
      if (line != "ply") return error(1, "a PLY file starts with the line \"ply\"");
      continue;
    }
    const std::vector<absl::string_view> words = absl::StrSplit(line, ' ', absl::SkipWhitespace());
    if (words.empty() || words[0] == "comment" || words[0] == "obj_info") continue;
    if (words[0] == "end_header") {
      ended = true;
      break;
    }
    if (words[0] == "format") {
      if (words.size() != 3 || words[2] != "1.0") {
        return error(line_number,
                     "expected \"format <ascii|binary_little_endian|"
                     "binary_big_endian> 1.0\"");
      }
      if (words[1] == "ascii") {
        header.encoding = Encoding::kAscii;
      } else if (words[1] == "binary_little_endian") {
        header.encoding = Encoding::kLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        header.encoding = Encoding::kBigEndian;
      } else {
        return error(line_number, absl::StrCat("unknown format \"", words[1], "\""));
      }
      format_seen = true;
    } else if (words[0] == "element") {
      uint64_t count = 0;
      const char* count_end = words.size() == 3 ? words[2].data() + words[2].size() : nullptr;
      if (count_end == nullptr || std::from_chars(words[2].data(), count_end, count) !=
                                      std::from_chars_result{count_end, std::errc()}) {
        return error(line_number, "expected \"element <name> <count>\"");
      }
      Element& element = header.elements.emplace_back();
      element.name = std::string(words[1]);
      element.count = count;
      element.header_line = line_number;
    } else if (words[0] == "property") {
      if (header.elements.empty()) return error(line_number, "a property before any element");
      Property property;
      if (words.size() == 5 && words[1] == "list") {
        const std::optional<ScalarType> count_type = ParseScalarType(words[2]);
        const std::optional<ScalarType> item_type = ParseScalarType(words[3]);
        if (!count_type || !item_type) {
          return error(line_number,
                       absl::StrCat("unknown type \"", !count_type ? words[2] : words[3], "\""));
        }
        if (!IsInteger(*count_type)) return error(line_number, "a list's count must be an integer");
        property.is_list = true;
        property.count_type = *count_type;
        property.type = *item_type;
        property.name = std::string(words[4]);
      } else if (words.size() == 3) {
        const std::optional<ScalarType> type = ParseScalarType(words[1]);
        if (!type) return error(line_number, absl::StrCat("unknown type \"", words[1], "\""));
        property.type = *type;
        property.name = std::string(words[2]);
      } else {
        return error(line_number,
                     "expected \"property <type> <name>\" or \"property list "
                     "<count type> <item type> <name>\"");
      }
      header.elements.back().properties.push_back(std::move(property));
    } else {
      return error(line_number, absl::StrCat("unknown keyword \"", words[0], "\""));
    }
  }
  if (!ended) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": PLY header has no end_header line in its first 1 MiB"));
  }
  if (!format_seen) return error(line_number, "end_header before any format line");
  header.body_offset = position;
  for (Element& element : header.elements) {
    bool has_list = false;
    for (const Property& p : element.properties) {
      has_list = has_list || p.is_list;
      element.min_size += p.is_list ? SizeOf(p.count_type) : SizeOf(p.type);
    }
    element.fixed_size = has_list ? 0 : element.min_size;
  }
  return header;
}

// Where each vertex property goes: an axis of the position, normal or UV, or nowhere.
enum class Slot : uint8_t { kNone, kX, kY, kZ, kNx, kNy, kNz, kU, kV };

// Reads scalars one at a time from the body, in the file's encoding. Every read is bounds
// checked; `failed` sticks once set, so a loop may test it after the element.
class BodyReader {
 public:
  BodyReader(std::string_view bytes, size_t offset, Encoding encoding)
      : bytes_(bytes), position_(offset), encoding_(encoding) {}

  size_t remaining() const { return bytes_.size() - position_; }
  bool failed() const { return failed_; }

  double ReadNumber(ScalarType type) {
    if (encoding_ == Encoding::kAscii) return ReadAscii(type);
    const size_t size = SizeOf(type);
    if (remaining() < size) {
      failed_ = true;
      return 0.0;
    }
    std::array<unsigned char, 8> raw{};
    std::memcpy(raw.data(), bytes_.data() + position_, size);
    position_ += size;
    if ((encoding_ == Encoding::kBigEndian) == (std::endian::native == std::endian::little)) {
      std::reverse(raw.begin(), raw.begin() + ptrdiff_t(size));
    }
    switch (type) {
      case ScalarType::kInt8:
        return double(std::bit_cast<int8_t>(raw[0]));
      case ScalarType::kUint8:
        return double(raw[0]);
      case ScalarType::kInt16:
        return double(Load<int16_t>(raw));
      case ScalarType::kUint16:
        return double(Load<uint16_t>(raw));
      case ScalarType::kInt32:
        return double(Load<int32_t>(raw));
      case ScalarType::kUint32:
        return double(Load<uint32_t>(raw));
      case ScalarType::kFloat32:
        return double(Load<float>(raw));
      case ScalarType::kFloat64:
        return Load<double>(raw);
    }
    return 0.0;
  }

  // Skips `count` elements of fixed binary size `size` at once.
  bool SkipBytes(uint64_t count, size_t size) {
    if (size != 0 && count > remaining() / size) return false;
    position_ += size_t(count) * size;
    return true;
  }

 private:
  template <typename T>
  static T Load(const std::array<unsigned char, 8>& raw) {
    T value;
    std::memcpy(&value, raw.data(), sizeof(T));
    return value;
  }

  double ReadAscii(ScalarType type) {
    while (position_ < bytes_.size() && absl::ascii_isspace(uint8_t(bytes_[position_])))
      ++position_;
    const char* begin = bytes_.data() + position_;
    const char* end = bytes_.data() + bytes_.size();
    double value = 0.0;
    std::from_chars_result parsed{};
    if (IsInteger(type)) {
      int64_t integer = 0;
      parsed = std::from_chars(begin, end, integer);
      value = double(integer);
    } else {
      parsed = std::from_chars(begin, end, value);
    }
    if (parsed.ec != std::errc() || begin == end ||
        (parsed.ptr != end && !absl::ascii_isspace(uint8_t(*parsed.ptr)))) {
      failed_ = true;
      return 0.0;
    }
    position_ = size_t(parsed.ptr - bytes_.data());
    return value;
  }

  std::string_view bytes_;
  size_t position_;
  Encoding encoding_;
  bool failed_ = false;
};

// A list count or index read as double holds every value of the integer types exactly.
bool IsIndex(double value) {
  return value >= 0.0 && value <= double(std::numeric_limits<uint32_t>::max()) &&
         value == double(uint64_t(value));
}

}  // namespace

absl::StatusOr<MeshData> ParsePly(std::string_view bytes, absl::string_view subject) {
  absl::StatusOr<Header> parsed = ParseHeader(bytes, subject);
  if (!parsed.ok()) return parsed.status();
  const Header& header = *parsed;

  const Element* vertex = nullptr;
  const Element* face = nullptr;
  for (const Element& element : header.elements) {
    if (element.name == "vertex" && vertex == nullptr) vertex = &element;
    if (element.name == "face" && face == nullptr) face = &element;
  }
  if (vertex == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": PLY header has no vertex element"));
  }
  if (vertex->count > std::numeric_limits<uint32_t>::max()) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": has ", vertex->count,
                                                   " vertices, more than 32-bit indices allow"));
  }
  std::vector<Slot> slots;
  bool has[9] = {};
  for (const Property& p : vertex->properties) {
    Slot slot = Slot::kNone;
    if (!p.is_list) {
      const std::string& n = p.name;
      if (n == "x") slot = Slot::kX;
      if (n == "y") slot = Slot::kY;
      if (n == "z") slot = Slot::kZ;
      if (n == "nx") slot = Slot::kNx;
      if (n == "ny") slot = Slot::kNy;
      if (n == "nz") slot = Slot::kNz;
    }
    slots.push_back(slot);
    has[int(slot)] = true;
  }
  for (const auto& [slot, axis] : {std::pair{Slot::kX, "x"}, {Slot::kY, "y"}, {Slot::kZ, "z"}}) {
    if (!has[int(slot)]) {
      return absl::InvalidArgumentError(absl::StrCat(subject,
                                                     ": PLY header declares no vertex property \"",
                                                     axis, "\" (positions need x, y, z)"));
    }
  }
  const bool keep_normals = has[int(Slot::kNx)] && has[int(Slot::kNy)] && has[int(Slot::kNz)];
  if (!keep_normals) {
    for (Slot& slot : slots) {
      if (slot == Slot::kNx || slot == Slot::kNy || slot == Slot::kNz) slot = Slot::kNone;
    }
  }
  // The first complete UV pair, in the order writers use them.
  bool keep_uvs = false;
  for (const auto& [u, v] :
       {std::pair{"u", "v"}, {"s", "t"}, {"texture_u", "texture_v"}, {"texture_s", "texture_t"}}) {
    int u_index = -1, v_index = -1;
    for (size_t i = 0; i < vertex->properties.size(); ++i) {
      if (vertex->properties[i].is_list) continue;
      if (vertex->properties[i].name == u) u_index = int(i);
      if (vertex->properties[i].name == v) v_index = int(i);
    }
    if (u_index >= 0 && v_index >= 0) {
      slots[size_t(u_index)] = Slot::kU;
      slots[size_t(v_index)] = Slot::kV;
      keep_uvs = true;
      break;
    }
  }
  int face_list = -1;
  if (face != nullptr) {
    for (size_t i = 0; i < face->properties.size(); ++i) {
      const Property& p = face->properties[i];
      if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index")) {
        if (!IsInteger(p.type)) {
          return absl::InvalidArgumentError(
              absl::StrCat(subject, ": PLY header line ", face->header_line + int(i) + 1,
                           ": face property \"", p.name, "\" must list integers"));
        }
        face_list = int(i);
        break;
      }
    }
  }
  if (face == nullptr || face_list < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        subject, ": PLY file has no face element with a vertex_indices list: no triangles"));
  }

  MeshData mesh;
  BodyReader body(bytes, header.body_offset, header.encoding);
  const bool binary = header.encoding != Encoding::kAscii;
  const auto truncated = [&](const Element& element, uint64_t index) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": ", element.name, " ", index, " of ", element.count, " is ",
                     binary ? "cut short: the file ends inside it" : "missing or not a number"));
  };
  for (const Element& element : header.elements) {
    // Before allocating: the body must hold `count` elements of at least their smallest size
    // (binary) or of one character per value (ascii), so a header cannot ask for more memory
    // than its file backs.
    const size_t least = binary ? element.min_size : element.properties.size();
    if (least != 0 && element.count > body.remaining() / least) {
      return absl::InvalidArgumentError(absl::StrCat(
          subject, ": PLY header line ", element.header_line, " declares ", element.count, " ",
          element.name, " elements, more than the ", body.remaining(), " bytes after it hold"));
    }
    if (&element == vertex) {
      mesh.positions.resize(size_t(element.count));
      if (keep_normals) mesh.normals.resize(size_t(element.count));
      if (keep_uvs) mesh.uvs.resize(size_t(element.count));
      for (uint64_t i = 0; i < element.count; ++i) {
        float values[9] = {};
        for (size_t p = 0; p < element.properties.size(); ++p) {
          const Property& property = element.properties[p];
          if (property.is_list) {
            const double n = body.ReadNumber(property.count_type);
            if (!IsIndex(n)) return truncated(element, i);
            for (uint64_t k = 0; k < uint64_t(n) && !body.failed(); ++k)
              body.ReadNumber(property.type);
            continue;
          }
          values[int(slots[p])] = float(body.ReadNumber(property.type));
        }
        if (body.failed()) return truncated(element, i);
        mesh.positions[size_t(i)] = {values[int(Slot::kX)], values[int(Slot::kY)],
                                     values[int(Slot::kZ)]};
        if (keep_normals) {
          mesh.normals[size_t(i)] = {values[int(Slot::kNx)], values[int(Slot::kNy)],
                                     values[int(Slot::kNz)]};
        }
        if (keep_uvs) mesh.uvs[size_t(i)] = {values[int(Slot::kU)], values[int(Slot::kV)]};
      }
    } else if (&element == face) {
      mesh.triangles.reserve(size_t(element.count));
      for (uint64_t f = 0; f < element.count; ++f) {
        for (size_t p = 0; p < element.properties.size(); ++p) {
          const Property& property = element.properties[p];
          if (!property.is_list) {
            body.ReadNumber(property.type);
            continue;
          }
          const double n = body.ReadNumber(property.count_type);
          if (body.failed()) return truncated(element, f);
          if (!IsIndex(n)) {
            return absl::InvalidArgumentError(
                absl::StrCat(subject, ": face ", f, " has ", n, " corners"));
          }
          const uint64_t corners = uint64_t(n);
          // A list cannot be longer than the bytes left, so `corners` is bounded here too.
          if (binary && corners > body.remaining() / SizeOf(property.type)) {
            return truncated(element, f);
          }
          uint32_t first = 0, previous = 0;
          for (uint64_t k = 0; k < corners; ++k) {
            const double value = body.ReadNumber(property.type);
            if (body.failed()) return truncated(element, f);
            if (int(p) != face_list) continue;
            // The range is checked once the vertices are read too (they may come after).
            if (!IsIndex(value)) {
              return absl::InvalidArgumentError(absl::StrCat(
                  subject, ": face ", f, " uses vertex index ", value, ", not an index"));
            }
            const uint32_t index = uint32_t(value);
            if (k == 0) {
              first = index;
            } else if (k >= 2) {
              mesh.triangles.push_back({first, previous, index});  // A fan from corner 0.
            }
            previous = index;
          }
        }
        if (body.failed()) return truncated(element, f);
      }
    } else if (element.properties.empty()) {
      continue;  // Holds no bytes, however many there are (a loop over `count` could hang).
    } else if (binary && element.fixed_size != 0) {
      if (!body.SkipBytes(element.count, element.fixed_size)) return truncated(element, 0);
    } else {
      for (uint64_t i = 0; i < element.count; ++i) {
        for (const Property& property : element.properties) {
          const uint64_t n =
              property.is_list ? uint64_t(std::max(0.0, body.ReadNumber(property.count_type))) : 1;
          if (binary && n > body.remaining()) return truncated(element, i);
          for (uint64_t k = 0; k < n && !body.failed(); ++k) body.ReadNumber(property.type);
        }
        if (body.failed()) return truncated(element, i);
      }
    }
  }
  if (absl::Status status = CheckTriangleIndices(mesh, subject); !status.ok()) return status;
  if (mesh.triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": contains no triangle meshes"));
  }
  return mesh;
}

absl::StatusOr<MeshData> ReadPlyFile(const std::filesystem::path& path, absl::string_view subject) {
  std::ifstream in(path, std::ios::binary);
  std::error_code error;
  const uintmax_t size = std::filesystem::file_size(path, error);
  if (!in || error) {
    return absl::InvalidArgumentError(
        absl::StrCat(subject, ": cannot be read: ", error ? error.message() : "cannot open"));
  }
  std::string bytes(size_t(size), '\0');
  in.read(bytes.data(), std::streamsize(bytes.size()));
  if (in.gcount() != std::streamsize(bytes.size())) {
    return absl::InvalidArgumentError(absl::StrCat(subject, ": cannot be read: short read"));
  }
  return ParsePly(bytes, subject);
}

}  // namespace tilecast::scene_internal
