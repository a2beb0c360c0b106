# The headless front end: build/mirrorcap (a contract path). Every <name>_command.cc here
# registers one subcommand (see commands.h).
file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_command.cc)
if(NOT TARGET mirrorcap_live)
  list(FILTER command_sources EXCLUDE REGEX "/(record|devices)_command\\.cc$")
endif()
add_executable(mirrorcap main.cc progress.cc ${command_sources})
target_link_libraries(mirrorcap PRIVATE mirrorcap_capture CLI11::CLI11 spdlog::spdlog
  opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
# Module libraries the commands use, as each module exists.
foreach(lib mirrorcap_jobs mirrorcap_calib mirrorcap_tracking mirrorcap_trajectories mirrorcap_details mirrorcap_live mirrorcap_animation)
  if(TARGET ${lib})
    target_link_libraries(mirrorcap PRIVATE ${lib})
  endif()
endforeach()
target_compile_definitions(mirrorcap PRIVATE MIRRORCAP_VERSION="${PROJECT_VERSION}")
