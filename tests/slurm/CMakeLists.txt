# The Slurm deployment (issue 18): deploy/slurm/'s batch scripts submitted
# with sbatch to a real single-node Slurm brought up for the test (root, the
# slurm-wlm and munge packages of scripts/install-deps.sh); see slurm_test.sh.
add_test(NAME slurm_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh ${CMAKE_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR})
# Its Slurm daemons listen on 6817 and 6818 (below the ephemeral ports the
# other tests' OS-chosen ports come from), so it may run beside them.
set_tests_properties(slurm_test PROPERTIES LABELS slurm TIMEOUT 600)
