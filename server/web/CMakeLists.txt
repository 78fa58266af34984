# The web dashboard (docs/dashboard.md): cpp-httplib (Debian's libcpp-httplib-dev) serving the
# embedded single-page app and a JSON/SSE API that calls RenderService with the user's token.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)  # Tests use it too.
find_package(OpenSSL REQUIRED)
find_package(Imath CONFIG REQUIRED)

file(GLOB web_static CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/static/*)
set(web_assets_cpp ${CMAKE_CURRENT_BINARY_DIR}/assets.cpp)
string(REPLACE ";" "|" web_static_list "${web_static}")  # One argument, not a list.
add_custom_command(
  OUTPUT ${web_assets_cpp}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${web_assets_cpp} -DBASE=${CMAKE_CURRENT_SOURCE_DIR}/static
          "-DINPUTS=${web_static_list}" -P ${PROJECT_SOURCE_DIR}/cmake/EmbedAssets.cmake
  DEPENDS ${web_static} ${PROJECT_SOURCE_DIR}/cmake/EmbedAssets.cmake
  COMMENT "Embedding the dashboard's static files"
  VERBATIM)

# The picture and the session cookie: no HTTP, no gRPC, tested alone.
add_library(tilecast_web_logic STATIC display_image.cpp session_cookie.cpp)
target_include_directories(tilecast_web_logic PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(tilecast_web_logic
  PUBLIC tilecast::types absl::statusor absl::time
  PRIVATE Imath::Imath OpenSSL::Crypto absl::strings tilecast::warnings tilecast::opt)
add_library(tilecast::web_logic ALIAS tilecast_web_logic)

add_library(tilecast_web STATIC web_server.cpp job_hub.cpp ${web_assets_cpp})
target_link_libraries(tilecast_web
  PUBLIC tilecast::web_logic tilecast::proto absl::statusor absl::time
  PRIVATE PkgConfig::CPP_HTTPLIB tilecast::wire tilecast::image_io tilecast::sync
          nlohmann_json::nlohmann_json spdlog::spdlog absl::strings tilecast::warnings
          tilecast::opt)
add_library(tilecast::web ALIAS tilecast_web)
