# One source, four plugins: {ISA, APF} x {plain, decomposed (HD)}.
foreach(variant "isa;1;0;Interacting simulated annealing (Gall et al. 2010)"
                "apf;0;0;Annealed particle filter (Deutscher and Reid 2005)"
                "hd_isa;1;1;Decomposed ISA: per-subspace weights and crossover by part (paper Eq. 12)"
                "hd_apf;0;1;Decomposed APF: per-subspace weights and crossover by part (paper Eq. 12)")
  list(GET variant 0 name)
  list(GET variant 1 isa)
  list(GET variant 2 decomposed)
  list(GET variant 3 summary)
  mocap_add_plugin(search ${name} annealing.cc)
  target_compile_definitions(mocap_search_${name} PRIVATE
    MOCAP_ANNEALING_ISA=${isa} MOCAP_ANNEALING_DECOMPOSED=${decomposed}
    MOCAP_SEARCH_NAME="${name}" MOCAP_SEARCH_SUMMARY="${summary}")
endforeach()
