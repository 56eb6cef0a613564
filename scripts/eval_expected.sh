#!/usr/bin/env bash
# issue 24's protocol evaluation of namounc_expected, most important first; every step resumes
set -u
cd /work/main
B=.venv/bin/namo-bench
$B calibration --strategy namounc_expected --workers 2 --out results/calibration-expected
$B overall --strategies namounc_expected --workers 2 --out results
$B overall --strategies namounc_expected_no_blockage_unc,namounc_expected_no_action_unc --workers 2 --out results
$B blockage --strategies namounc_expected,namounc_expected_no_blockage_unc --workers 2 --out results
$B action --strategies namounc_expected,namounc_expected_no_action_unc --workers 2 --out results
echo EVAL DONE
