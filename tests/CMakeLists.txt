# Unit tests run in milliseconds; tests/solver runs the real OpenFOAM solver for a few time units.
add_subdirectory(learning)
if(NOT PERCEPTFOAM_LEARNING_ONLY)
  add_subdirectory(driver)
  add_subdirectory(faults)
  # openfoam/apt-deb-src.sh (the deb-src list of prepare-openfoam-source.sh) on fake apt roots:
  # bash only, no network, under a second; also where the plugin is not built.
  add_test(NAME openfoam_source.apt_deb_src
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/openfoam_source/apt_deb_src_test.sh)
  set_tests_properties(openfoam_source.apt_deb_src PROPERTIES LABELS driver)
  # tools/rl_campaign.py (endpoints, exact permutation tests) on fabricated logs with known answers.
  add_test(NAME tools.rl_campaign
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_campaign_test.py)
  set_tests_properties(tools.rl_campaign PROPERTIES LABELS driver)
  # tools/perception_study.py: its statistics on known answers, and a tiny study run, resumed and
  # analysed with the real driver on committed data.
  add_test(NAME tools.perception_study
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/perception_study_test.py
                   $<TARGET_FILE:driver>)
  set_tests_properties(tools.perception_study PROPERTIES LABELS driver)
  # Weights round-tripped through PyTorch (Debian's python3-torch): edited there, loaded by C++,
  # the same outputs to 1e-6; stale checksums refused with the way out, restamp-weights.
  add_test(NAME tools.torch_roundtrip
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/torch_roundtrip_test.py
                   $<TARGET_FILE:driver>)
  set_tests_properties(tools.torch_roundtrip PROPERTIES LABELS driver)
  # docs/learning.md's PyTorch twin, extracted from the page and run on every committed weights
  # file (and a perceive net with label_mean/label_std): it loads each, and h and the heads equal
  # `driver infer`'s.
  add_test(NAME tools.docs_twin
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/docs_twin_test.py
                   $<TARGET_FILE:driver>)
  set_tests_properties(tools.docs_twin PROPERTIES LABELS "driver;tools")
  # tools/convert_weights.py run by its shebang: the state_dict's standardisation, a saved module
  # refused, tensor names and shapes checked against --like.
  add_test(NAME tools.convert_weights
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/convert_weights_test.py)
  set_tests_properties(tools.convert_weights PROPERTIES LABELS "driver;tools")
  # tools/pack_run_folder.sh (how an rl campaign crosses sessions) on a fabricated output folder.
  add_test(NAME tools.pack_run_folder
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/pack_run_folder_test.sh)
  set_tests_properties(tools.pack_run_folder PROPERTIES LABELS driver)
  # tools/rl_fork_state.py (a developed-flow state from where a run stopped) on a fabricated run.
  add_test(NAME tools.rl_fork_state
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_fork_state_test.py)
  set_tests_properties(tools.rl_fork_state PROPERTIES LABELS driver)
  # tools/rl_gap.py (the diagnostics of the learners' gap to stationary) on fabricated logs.
  add_test(NAME tools.rl_gap
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_gap_test.py)
  set_tests_properties(tools.rl_gap PROPERTIES LABELS driver)
  # tools/headroom.py (the headroom sweep's task metrics, selection and verdict) on fabricated runs.
  add_test(NAME tools.headroom
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/headroom_test.py)
  set_tests_properties(tools.headroom PROPERTIES LABELS driver)
  # tools/rl_trust_region.py (how far the learners' PPO updates went) on fabricated logs.
  add_test(NAME tools.rl_trust_region
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_trust_region_test.py)
  set_tests_properties(tools.rl_trust_region PROPERTIES LABELS driver)
  # tools/rl_calibration.py (the small mesh's reference levels against the medium mesh's).
  add_test(NAME tools.rl_calibration
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_calibration_test.py)
  set_tests_properties(tools.rl_calibration PROPERTIES LABELS driver)
  # tools/rl_progress.py (an rl campaign's episodes and hours left) on fabricated logs.
  add_test(NAME tools.rl_progress
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_progress_test.py)
  set_tests_properties(tools.rl_progress PROPERTIES LABELS driver)
  # tools/rl_queue.py (an rl campaign's runs, one process a run, on a fixed number of cores) with
  # the real driver on the synthetic environment: the same runs as one process per encoder.
  add_test(NAME tools.rl_queue
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_queue_test.py
                   $<TARGET_FILE:driver>
                   ${PROJECT_SOURCE_DIR}/data/pretrained/paper-selected/encoder.json)
  set_tests_properties(tools.rl_queue PROPERTIES LABELS driver)
  # tools/campaign.sh analyse (an rl campaign's result, refused while a run is unfinished) on
  # fabricated runs.
  add_test(NAME tools.campaign_analyse
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/campaign_analyse_test.py)
  set_tests_properties(tools.campaign_analyse PROPERTIES LABELS driver)
  # tools/campaign.sh finish (an rl campaign stopped at its episodes' ends) on stand-in drivers.
  add_test(NAME tools.campaign_finish
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/campaign_finish_test.sh)
  set_tests_properties(tools.campaign_finish PROPERTIES LABELS driver)
  # tools/compare_cases.py and tools/rl_table.py on a fabricated samples.h5 / summary.json.
  add_test(NAME tools.compare_cases
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/compare_cases_test.py)
  set_tests_properties(tools.compare_cases PROPERTIES LABELS driver)
  add_test(NAME tools.rl_table
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rl_table_test.py)
  set_tests_properties(tools.rl_table PROPERTIES LABELS driver)
  # docs/results.md equals what tools/make_results_doc.py writes from the committed data/ now.
  add_test(NAME tools.results_doc
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/make_results_doc_test.py)
  set_tests_properties(tools.results_doc PROPERTIES LABELS driver)
  # docs/config.md equals `driver config-docs`: the reference cannot drift from the parsers.
  add_test(NAME driver.config_docs
           COMMAND sh -c "\"$1\" config-docs | diff -u \"$2\" - && echo docs/config.md is current"
                   config_docs $<TARGET_FILE:driver> ${PROJECT_SOURCE_DIR}/docs/config.md)
  set_tests_properties(driver.config_docs PROPERTIES LABELS driver)
  # The Python module perceptfoam (python/): Gymnasium's API on the synthetic wake, with a numpy
  # policy gradient that must find the known optimum against a no-update control; and two steps
  # on the real solver, checked against the samples it wrote.
  if(TARGET perceptfoam_core)
    add_test(NAME python.env_synthetic
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/env_synthetic_test.py
                     $<TARGET_FILE:driver>)
    set_tests_properties(python.env_synthetic PROPERTIES LABELS driver
                         ENVIRONMENT PYTHONPATH=${CMAKE_BINARY_DIR}/python)
    # An environment's life (close and `with` free its name; closed, it refuses reset and step)
    # and make's config files (comments; missing, invalid or a list: named errors).
    add_test(NAME python.env_lifecycle
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/env_lifecycle_test.py)
    set_tests_properties(python.env_lifecycle PROPERTIES LABELS "driver;python"
                         ENVIRONMENT PYTHONPATH=${CMAKE_BINARY_DIR}/python)
    if(PERCEPTFOAM_BUILD_OPENFOAM_PLUGIN)
      add_test(NAME python.env_openfoam
               COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/env_openfoam_test.py
                       ${CMAKE_BINARY_DIR}/solver-tests/python-env)
      set_tests_properties(python.env_openfoam PROPERTIES LABELS solver TIMEOUT 600
                           ENVIRONMENT PYTHONPATH=${CMAKE_BINARY_DIR}/python)
    endif()
  endif()
  if(PERCEPTFOAM_BUILD_OPENFOAM_PLUGIN)
    add_subdirectory(solver)
    add_subdirectory(slurm)
  endif()
endif()
