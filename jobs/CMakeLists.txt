# The job layer (jobs/include/mirrorcap/jobs/job.h): one options struct plus a run function
# per long job, driven by the CLI and the GUI alike.
add_library(mirrorcap_jobs
  src/job.cc
  src/take_inputs.cc
  src/track_job.cc
  src/reconstruct_job.cc
  src/details_jobs.cc
  src/calibrate_job.cc
  src/process_job.cc
  src/review.cc
)
target_include_directories(mirrorcap_jobs PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(mirrorcap_jobs
  PUBLIC mirrorcap_tracking mirrorcap_trajectories mirrorcap_details mirrorcap_calib
         mirrorcap_capture mirrorcap_common
  PRIVATE nlohmann_json::nlohmann_json opencv_imgcodecs)
if(TARGET mirrorcap_live)
  target_sources(mirrorcap_jobs PRIVATE src/record_job.cc)
  target_link_libraries(mirrorcap_jobs PUBLIC mirrorcap_live)
  target_compile_definitions(mirrorcap_jobs PUBLIC MIRRORCAP_HAVE_LIVE=1)
endif()
