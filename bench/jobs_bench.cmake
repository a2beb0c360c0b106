# The session's edit-and-save path on a 10-minute take (journal vs whole-file rewrite).
if(TARGET mirrorcap_tracking)
  mirrorcap_add_bench(bench_session SOURCES bench_session.cc LIBS mirrorcap_tracking)
endif()
