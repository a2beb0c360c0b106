# The headless front end: build/mirrorcap (a contract path).
add_executable(mirrorcap
  main.cc
  commands.h
  info_command.cc
  views_command.cc
)
target_link_libraries(mirrorcap PRIVATE mirrorcap_capture CLI11::CLI11 spdlog::spdlog
  opencv_imgcodecs nlohmann_json::nlohmann_json)
target_compile_definitions(mirrorcap PRIVATE MIRRORCAP_VERSION="${PROJECT_VERSION}")
