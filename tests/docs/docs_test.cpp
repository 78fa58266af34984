// The operator documentation against the binaries it documents. docs/operations.md has one
// flag table per binary; each row must name a flag that the binary's --help lists, with the same
// default and environment variable, and every flag --help lists must have a row. The command
// lines shown in README.md, deploy/README.md and docs/*.md may use only flags and subcommands
// that exist. The binaries run as child processes; their paths come from CMake
// (tests/docs/CMakeLists.txt).
#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

const std::filesystem::path kSourceDir = TILECAST_SOURCE_DIR;

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together.
};

CommandResult RunCommand(const std::string& command_line) {
  CommandResult result;
  FILE* pipe = popen((command_line + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return result;
  char buffer[4096];
  size_t n = 0;
  while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string Trim(const std::string& s) {
  const size_t begin = s.find_first_not_of(" \t");
  if (begin == std::string::npos) return "";
  return s.substr(begin, s.find_last_not_of(" \t") - begin + 1);
}

std::vector<std::string> Split(const std::string& s, char separator) {
  std::vector<std::string> parts;
  std::stringstream in(s);
  for (std::string part; std::getline(in, part, separator);) parts.push_back(Trim(part));
  return parts;
}

std::vector<std::string> CodeSpans(const std::string& s) {
  std::vector<std::string> spans;
  static const std::regex kCode("`([^`]*)`");
  for (auto it = std::sregex_iterator(s.begin(), s.end(), kCode); it != std::sregex_iterator();
       ++it) {
    spans.push_back((*it)[1]);
  }
  return spans;
}

// ---------------------------------------------------------------------------------------------
// --help as CLI11 2.x prints it: "  NAMES[ TYPE[=DEFAULT]][ REQUIRED][ (Env:NAME)]  description"
// under "Options:", subcommand names under "Subcommands:".

struct HelpOption {
  std::set<std::string> names;  // "-o", "--output"
  bool takes_value = false;     // Has a TYPE; add_flag options have none.
  std::string type;             // "INT:INT in [0 - 64]"
  std::optional<std::string> default_value;
  bool required = false;
  std::optional<std::string> env;
};

struct Help {
  std::map<std::string, HelpOption> options;  // By long name.
  std::vector<std::string> subcommands;
  std::vector<std::string> unparsed_lines;  // Option lines this parser did not understand.
};

std::string LongName(const std::set<std::string>& names) {
  for (const std::string& name : names) {
    if (name.rfind("--", 0) == 0) return name;
  }
  return names.empty() ? "" : *names.begin();
}

Help ParseHelp(const std::string& text) {
  // Validator descriptions in the type: "INT:INT in [0 - 64]", "INT:NONNEGATIVE", "TEXT:FILE",
  // "TEXT:{normal,full}".
  static const std::regex kOptionLine(
      R"(^  (-[^ ]+)(?: ([A-Z]+(?::(?:[A-Z]+(?: in \[[^\]]*\])?|\{[^}]*\}))*)(?:=(\S+))?)?)"
      R"(( REQUIRED)?)"
      R"((?: \(Env:([A-Z0-9_]+)\))?(\s|$))");
  static const std::regex kSubcommandLine(R"(^  ([a-z][a-z-]*)(\s|$))");
  Help help;
  std::string section;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line[0] != ' ') {
      section = Trim(line);
      continue;
    }
    std::smatch m;
    if (section == "Options:" && line.rfind("  -", 0) == 0) {
      if (!std::regex_search(line, m, kOptionLine)) {
        help.unparsed_lines.push_back(line);
        continue;
      }
      HelpOption option;
      for (const std::string& name : Split(m[1], ',')) option.names.insert(name);
      option.takes_value = m[2].matched;
      option.type = m[2];
      if (m[3].matched) option.default_value = m[3];
      option.required = m[4].matched;
      if (m[5].matched) option.env = m[5];
      help.options[LongName(option.names)] = option;
    } else if (section == "Subcommands:" && std::regex_search(line, m, kSubcommandLine)) {
      help.subcommands.push_back(m[1]);
    }
  }
  return help;
}

Help HelpOf(const std::string& command_line) {
  const CommandResult result = RunCommand(command_line + " --help");
  EXPECT_EQ(result.exit_code, 0) << command_line << " --help:\n" << result.output;
  Help help = ParseHelp(result.output);
  EXPECT_TRUE(help.unparsed_lines.empty())
      << command_line << " --help has option lines this test cannot read (CLI11's format "
      << "changed?), first: \"" << (help.unparsed_lines.empty() ? "" : help.unparsed_lines[0])
      << "\"";
  EXPECT_FALSE(help.options.empty()) << command_line << " --help lists no options:\n"
                                     << result.output;
  return help;
}

// ---------------------------------------------------------------------------------------------
// docs/operations.md: under "### `BINARY`", a table with the columns flag, [commands,] env,
// default. The default cell starts with a code span when --help prints a default (the span is
// that default), reads "required" when the flag is required, and is prose otherwise (the
// default is decided at run time, or the flag is a switch).

struct DocRow {
  int line = 0;
  std::set<std::string> names;
  std::vector<std::string> commands;  // "tilecast" itself for options before the subcommand.
  std::optional<std::string> env;
  std::optional<std::string> default_value;
  bool required = false;
  std::string meaning;
};

std::map<std::string, std::vector<DocRow>> ParseFlagTables(const std::string& markdown) {
  static const std::regex kHeading(R"(^### `([a-z-]+)`)");
  std::map<std::string, std::vector<DocRow>> tables;
  std::string binary;
  std::map<std::string, size_t> column;  // Header name -> cell index.
  std::istringstream in(markdown);
  int line_number = 0;
  for (std::string line; std::getline(in, line);) {
    ++line_number;
    std::smatch m;
    if (std::regex_search(line, m, kHeading)) {
      binary = m[1];
      column.clear();
      continue;
    }
    if (line.rfind("#", 0) == 0) binary.clear();
    if (binary.empty() || line.rfind("|", 0) != 0) continue;
    std::vector<std::string> cells = Split(line.substr(1, line.rfind('|') - 1), '|');
    if (column.empty()) {
      for (size_t i = 0; i < cells.size(); ++i) column[cells[i]] = i;
      continue;
    }
    if (cells[0].rfind("---", 0) == 0) continue;
    auto cell = [&](const std::string& name) {
      auto it = column.find(name);
      return it == column.end() || it->second >= cells.size() ? std::string() : cells[it->second];
    };
    DocRow row;
    row.line = line_number;
    for (const std::string& name : CodeSpans(cell("flag"))) row.names.insert(name);
    if (column.count("commands")) {
      for (const std::string& command :
           Split(cell("commands").substr(0, cell("commands").find('(')), ','))
        row.commands.push_back(command);
    } else {
      row.commands.push_back(binary);
    }
    const std::vector<std::string> env = CodeSpans(cell("env"));
    if (!env.empty()) row.env = env[0];
    const std::string default_cell = cell("default");
    if (default_cell.rfind("`", 0) == 0) {
      row.default_value = CodeSpans(default_cell)[0];
    } else if (default_cell.rfind("required", 0) == 0) {
      row.required = true;
    }
    row.meaning = cell("meaning");
    tables[binary].push_back(row);
  }
  return tables;
}

std::string Describe(const std::optional<std::string>& value) {
  return value ? "`" + *value + "`" : "none";
}

// One command's flags: documented rows against --help, both ways.
void ExpectDocumented(const std::string& command, const Help& help,
                      const std::vector<const DocRow*>& rows) {
  std::set<std::string> documented;
  for (const DocRow* row : rows) {
    const std::string where = "docs/operations.md:" + std::to_string(row->line) + " (" + command +
                              " " + LongName(row->names) + "): ";
    const std::string name = LongName(row->names);
    EXPECT_TRUE(documented.insert(name).second) << where << "documented twice";
    auto it = help.options.find(name);
    if (it == help.options.end()) {
      ADD_FAILURE() << where << "`" << command << " --help` has no such flag";
      continue;
    }
    const HelpOption& option = it->second;
    EXPECT_EQ(row->names, option.names) << where << "names differ from --help";
    EXPECT_EQ(row->env, option.env)
        << where << "env " << Describe(row->env) << ", --help says " << Describe(option.env);
    EXPECT_EQ(row->default_value, option.default_value)
        << where << "default " << Describe(row->default_value) << ", --help says "
        << Describe(option.default_value);
    EXPECT_EQ(row->required, option.required)
        << where << (option.required ? "--help says REQUIRED" : "documented as required");
    // A range check shows in --help as "INT in [A - B]"; the doc must give it as "[A, B]".
    static const std::regex kRange(R"(in \[(-?[0-9]+) - (-?[0-9]+)\])");
    std::smatch range;
    if (std::regex_search(option.type, range, kRange)) {
      const std::string expected = "[" + range[1].str() + ", " + range[2].str() + "]";
      EXPECT_NE(row->meaning.find(expected), std::string::npos)
          << where << "--help checks the range " << expected << ", the meaning does not say so: \""
          << row->meaning << "\"";
    }
  }
  for (const auto& [name, option] : help.options) {
    if (name == "--help") continue;
    EXPECT_TRUE(documented.count(name))
        << "`" << command << " --help` lists " << name << ", docs/operations.md does not";
  }
}

std::vector<const DocRow*> RowsFor(const std::vector<DocRow>& table, const std::string& command) {
  std::vector<const DocRow*> rows;
  for (const DocRow& row : table) {
    for (const std::string& c : row.commands) {
      if (c == command) rows.push_back(&row);
    }
  }
  return rows;
}

const std::map<std::string, std::vector<DocRow>>& OperationsTables() {
  static const auto* tables = new std::map<std::string, std::vector<DocRow>>(
      ParseFlagTables(ReadFile(kSourceDir / "docs/operations.md")));
  return *tables;
}

TEST(OperationsDoc, CoordinatorFlagsAreTheHelpFlags) {
  ASSERT_TRUE(OperationsTables().count("tilecast-coordinator"));
  const std::vector<DocRow>& table = OperationsTables().at("tilecast-coordinator");
  ExpectDocumented("tilecast-coordinator", HelpOf(TILECAST_COORDINATOR_BIN),
                   RowsFor(table, "tilecast-coordinator"));
}

TEST(OperationsDoc, WorkerFlagsAreTheHelpFlags) {
  ASSERT_TRUE(OperationsTables().count("tilecast-worker"));
  const std::vector<DocRow>& table = OperationsTables().at("tilecast-worker");
  ExpectDocumented("tilecast-worker", HelpOf(TILECAST_WORKER_BIN),
                   RowsFor(table, "tilecast-worker"));
}

// `tilecast` and each subcommand its --help lists; every row names commands that exist.
TEST(OperationsDoc, CliFlagsAreTheHelpFlagsOfEverySubcommand) {
  ASSERT_TRUE(OperationsTables().count("tilecast"));
  const std::vector<DocRow>& table = OperationsTables().at("tilecast");
  const Help top = HelpOf(TILECAST_CLIENT_BIN);
  EXPECT_GE(top.subcommands.size(), 8u) << "tilecast --help lists too few subcommands";
  std::set<std::string> commands = {"tilecast"};
  ExpectDocumented("tilecast", top, RowsFor(table, "tilecast"));
  for (const std::string& sub : top.subcommands) {
    commands.insert(sub);
    ExpectDocumented("tilecast " + sub, HelpOf(std::string(TILECAST_CLIENT_BIN) + " " + sub),
                     RowsFor(table, sub));
  }
  for (const DocRow& row : table) {
    for (const std::string& command : row.commands) {
      EXPECT_TRUE(commands.count(command)) << "docs/operations.md:" << row.line << ": `" << command
                                           << "` is not `tilecast` or one of its subcommands";
    }
  }
}

// The table parser itself: a wrong row must be caught, or the tests above prove nothing.
TEST(OperationsDoc, WrongRowsAreReported) {
  const Help help = ParseHelp(
      "Options:\n"
      "  -h,--help                   Print this help message and exit\n"
      "  --default-tile INT=32 (Env:TILECAST_DEFAULT_TILE)\n"
      "                              Tile size\n"
      "  --max-depth INT:INT in [0 - 64]=5\n"
      "  --coordinator TEXT REQUIRED (Env:TILECAST_COORDINATOR)\n"
      "  --no-duplicates (Env:TILECAST_NO_DUPLICATES)\n");
  ASSERT_TRUE(help.unparsed_lines.empty()) << help.unparsed_lines[0];
  EXPECT_EQ(help.options.at("--default-tile").default_value, "32");
  EXPECT_EQ(help.options.at("--max-depth").type, "INT:INT in [0 - 64]");
  EXPECT_EQ(help.options.at("--max-depth").default_value, "5");
  EXPECT_TRUE(help.options.at("--coordinator").required);
  EXPECT_EQ(help.options.at("--no-duplicates").env, "TILECAST_NO_DUPLICATES");
  EXPECT_FALSE(help.options.at("--no-duplicates").takes_value);

  const auto tables = ParseFlagTables(
      "### `x`\n\n"
      "| flag | env | default | meaning |\n"
      "| --- | --- | --- | --- |\n"
      "| `--default-tile` | `TILECAST_DEFAULT_TILE` | `16` | |\n"
      "| `--max-depth` | `TILECAST_MAX_DEPTH` | `5` | bounces, in [0, 1000] |\n"
      "| `--coordinator` | `TILECAST_COORDINATOR` | required | |\n");
  std::vector<const DocRow*> rows = RowsFor(tables.at("x"), "x");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0]->default_value, "16");
  EXPECT_EQ(rows[1]->env, "TILECAST_MAX_DEPTH");
  EXPECT_TRUE(rows[2]->required);
  // Four mismatches: the default of --default-tile, the env and the range of --max-depth, the
  // undocumented --no-duplicates.
  ::testing::TestPartResultArray failures;
  {
    ::testing::ScopedFakeTestPartResultReporter reporter(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &failures);
    ExpectDocumented("x", help, rows);
  }
  ASSERT_EQ(failures.size(), 4);
  EXPECT_NE(std::string(failures.GetTestPartResult(0).message()).find("--help says `32`"),
            std::string::npos)
      << failures.GetTestPartResult(0).message();
  EXPECT_NE(std::string(failures.GetTestPartResult(1).message()).find("env `TILECAST_MAX_DEPTH`"),
            std::string::npos)
      << failures.GetTestPartResult(1).message();
  EXPECT_NE(std::string(failures.GetTestPartResult(2).message()).find("range [0, 64]"),
            std::string::npos)
      << failures.GetTestPartResult(2).message();
  EXPECT_NE(std::string(failures.GetTestPartResult(3).message()).find("lists --no-duplicates"),
            std::string::npos)
      << failures.GetTestPartResult(3).message();
}

// ---------------------------------------------------------------------------------------------
// Command lines in the README and docs: the flags and subcommands they use must exist.

struct Binary {
  std::string name;
  std::string path;
};

const std::vector<Binary>& Binaries() {
  static const auto* binaries =
      new std::vector<Binary>{{"tilecast-coordinator", TILECAST_COORDINATOR_BIN},
                              {"tilecast-worker", TILECAST_WORKER_BIN},
                              {"tilecast", TILECAST_CLIENT_BIN}};
  return *binaries;
}

const Help& CachedHelp(const std::string& command_line) {
  static auto* cache = new std::map<std::string, Help>;
  auto it = cache->find(command_line);
  if (it == cache->end()) it = cache->emplace(command_line, HelpOf(command_line)).first;
  return it->second;
}

// "build/client/tilecast" or "tilecast" -> the binary, when the token names one.
const Binary* BinaryNamed(const std::string& token) {
  const std::string base = std::filesystem::path(token).filename().string();
  for (const Binary& binary : Binaries()) {
    if (base == binary.name) return &binary;
  }
  return nullptr;
}

// Checks one command line's arguments (the tokens after the binary): its subcommand, when the
// binary has subcommands, and every flag, looked up in the subcommand's --help and then the
// binary's own. README's shorthand "tilecast jobs | status JOB | ..." passes each segment
// after a pipe here as the arguments of the same binary.
void ExpectValidCommand(const Binary& binary, const std::vector<std::string>& args,
                        const std::string& where) {
  const Help& top = CachedHelp(binary.path);
  const Help* help = &top;
  bool have_subcommand = top.subcommands.empty();
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg.size() > 1 && arg[0] == '-') {
      const std::string name = arg.substr(0, arg.find('='));
      const HelpOption* option = nullptr;
      for (const Help* h : {help, &top}) {
        for (const auto& [long_name, o] : h->options) {
          if (o.names.count(name)) option = &o;
        }
        if (option) break;
      }
      if (option == nullptr) {
        ADD_FAILURE() << where << ": " << binary.name << " has no flag " << name;
      } else if (option->takes_value && arg.find('=') == std::string::npos) {
        ++i;
      }
    } else if (!have_subcommand) {
      have_subcommand = true;
      bool known = false;
      for (const std::string& sub : top.subcommands) known = known || sub == arg;
      if (!known) {
        ADD_FAILURE() << where << ": " << binary.name << " has no subcommand " << arg;
        return;
      }
      help = &CachedHelp(binary.path + " " + arg);
    }
  }
}

TEST(DocCommandLines, UseOnlyFlagsAndSubcommandsThatExist) {
  std::vector<std::filesystem::path> files = {kSourceDir / "README.md",
                                              kSourceDir / "deploy/README.md"};
  for (const auto& entry : std::filesystem::directory_iterator(kSourceDir / "docs")) {
    if (entry.path().extension() == ".md") files.push_back(entry.path());
  }
  int commands_checked = 0;
  for (const std::filesystem::path& file : files) {
    std::istringstream in(ReadFile(file));
    bool in_code = false;
    int line_number = 0;
    for (std::string line; std::getline(in, line);) {
      ++line_number;
      if (Trim(line).rfind("```", 0) == 0) {
        in_code = !in_code;
        continue;
      }
      if (!in_code) continue;
      const std::string command = Trim(line.substr(0, line.find(" #")));
      const Binary* binary = nullptr;
      for (const std::string& segment : Split(command, '|')) {
        std::vector<std::string> tokens;
        std::istringstream words(segment);
        for (std::string word; words >> word;) tokens.push_back(word);
        if (tokens.empty()) continue;
        const Binary* named = BinaryNamed(tokens[0]);
        if (named != nullptr) {
          binary = named;
          tokens.erase(tokens.begin());
        } else if (binary == nullptr) {
          break;  // Not a tilecast command line.
        }
        ExpectValidCommand(*binary, tokens,
                           file.filename().string() + ":" + std::to_string(line_number));
        ++commands_checked;
      }
    }
  }
  EXPECT_GE(commands_checked, 20) << "found too few tilecast command lines in the docs";
}

// ---------------------------------------------------------------------------------------------
// The CLI's bounds on render settings are the scene format's (docs/scene-format.md): --help
// states the limits the coordinator enforces, and the CLI refuses a value beyond them itself.

std::pair<int, int> SceneFormatBounds(const std::string& field) {
  const std::regex kRow("^\\| `" + field + "` \\|[^|]*\\|[^|]*\\| (-?[0-9]+) – ([0-9]+)");
  std::istringstream in(ReadFile(kSourceDir / "docs/scene-format.md"));
  for (std::string line; std::getline(in, line);) {
    std::smatch m;
    if (std::regex_search(line, m, kRow)) return {std::stoi(m[1]), std::stoi(m[2])};
  }
  ADD_FAILURE() << "docs/scene-format.md has no bounds for " << field;
  return {0, 0};
}

TEST(CliBounds, SppAndMaxDepthRangesAreTheSceneFormats) {
  for (const char* sub : {"render", "submit"}) {
    const Help& help = CachedHelp(std::string(TILECAST_CLIENT_BIN) + " " + sub);
    for (const auto& [flag, field] : {std::pair{"--spp", "spp"}, {"--max-depth", "max_depth"}}) {
      const auto [low, high] = SceneFormatBounds(field);
      ASSERT_TRUE(help.options.count(flag)) << sub << " " << flag;
      EXPECT_NE(help.options.at(flag).type.find("[" + std::to_string(low) + " - " +
                                                std::to_string(high) + "]"),
                std::string::npos)
          << "tilecast " << sub << " --help: " << flag << " " << help.options.at(flag).type;
    }
  }
}

TEST(CliBounds, MaxDepthAboveTheLimitIsRejectedAndTheLimitRenders) {
  const auto [low, high] = SceneFormatBounds("max_depth");
  ASSERT_EQ(low, 0);
  const std::filesystem::path out = std::filesystem::temp_directory_path() /
                                    ("tilecast_docs_test_" + std::to_string(getpid()) + ".png");
  const std::string render = std::string(TILECAST_CLIENT_BIN) + " render " +
                             (kSourceDir / "scenes/cornell_box.json").string() +
                             " --size 16x12 --spp 1 --threads 1 -o " + out.string();

  const CommandResult too_deep = RunCommand(render + " --max-depth " + std::to_string(high + 1));
  EXPECT_EQ(too_deep.exit_code, 105) << too_deep.output;  // CLI11's ValidationError.
  EXPECT_NE(too_deep.output.find("--max-depth"), std::string::npos) << too_deep.output;
  EXPECT_FALSE(std::filesystem::exists(out));

  const CommandResult deepest = RunCommand(render + " --max-depth " + std::to_string(high));
  EXPECT_EQ(deepest.exit_code, 0) << deepest.output;
  EXPECT_TRUE(std::filesystem::exists(out)) << deepest.output;
  std::filesystem::remove(out);
}

}  // namespace
