# The pre-registered design of `stbphd reproduce` (docs/metrics.md, "Deciding a claim";
# read by stbphd_cli/report/design.py). Written before the confirmatory run: each claim with
# its metric, direction, smallest effect of interest (sesoi, in the unit of its estimand),
# family, worlds, settings and N (the trials it is decided on: trials 0 .. n-1 of the seed
# below). Each experiment runs `design` trials (the largest n of its claims), `quick` for
# `stbphd reproduce --quick` (a labelled smoke design: every claim, both worlds, few
# trials) and `pilot` for `stbphd reproduce --plan` (the a priori power analysis on the
# pilot seed, which the confirmatory run never reuses).
#
# How the N were derived: `stbphd reproduce --plan` ran the pilot design (seed 1000: table3
# 10 trials, table4 20, table5 20, table7 10, mismatch 10, timing 8 x 3 runs; 32 min on the
# shared 2-core machine) and gave each claim the N at which its verdict has 80 % power at the
# pilot's estimate, level alpha / m (stats.planned_n: Student-t approximation at the trimmed
# mean's degrees of freedom, the pilot's sd raised to its 80 % upper confidence bound), the
# largest over its rows, at least 10 and at most the experiment's cap (a claim whose pilot
# effect lies on the edge of its sesoi asks for any N; the cap is the budget: table4 and
# mismatch are capped below the pilot's 200 and 60 so that the design runs in ~1.5 h on
# today's pipeline and in minutes on the batched one). The pilot's figure is beside each n.
# One n was raised above its pilot's afterwards, for a reason outside the power analysis:
# t4_time, from 10 to its cap 40, so that its verdicts reproduce from run to run on this VM
# (the verdicts were the same at both; the reason is beside it).
#
# Directions: `paper` reads the sign of (STB-PHD - other) from data/paper_tables.csv
# (paper_metric: which of its columns), the others restate the paper's text (quoted).
alpha: 0.05
seed: 0
pilot_seed: 1000

experiments:
  # design: the largest n of its claims; cap: the budget the power analysis may ask for
  table3: {design: 10, quick: 3, pilot: 10, cap: 100}
  table4: {design: 100, quick: 4, pilot: 20, cap: 100}
  table5: {design: 200, quick: 6, pilot: 20, cap: 200}
  table7: {design: 100, quick: 3, pilot: 10, cap: 100}
  mismatch: {design: 30, quick: 3, pilot: 10, cap: 30}
  # The timing experiments' quick trials are the design's (only the repeats are fewer): at 6
  # (timing_table4) and 20 (timing_table5) two quick runs split on borderline computation-time
  # rows (equivalent / undecided); the design's N cost ~10 s and ~20 s more. timing_table4 at
  # its cap, 40, not the pilot's 10: see t4_time below
  timing_table4: {design: 40, quick: 40, pilot: 8, cap: 40, repeats: {design: 5, quick: 3, pilot: 3}}
  timing_table5: {design: 40, quick: 40, pilot: 8, cap: 40, repeats: {design: 5, quick: 3, pilot: 3}}
  timing_table7: {design: 10, quick: 10, pilot: 8, cap: 40, repeats: {design: 5, quick: 3, pilot: 3}}

claims:
  # Table 3: "the motion model effectively captured the CoG trajectory ... with no
  # trajectory drift observed" (Section 4.3.1). Units: every volume's trials pooled.
  - id: t3_reference
    kind: drift
    claim: "table3 no drift: the motion model's reference keeps its distance to the true CoG over the lift (slope of |reference - truth|)"
    experiment: table3
    metric: drift
    series: ref
    unit: cm/s
    direction: equal
    sesoi: 0.1
    family: t3
    n: 10  # pilot: 10
  - id: t3_ospa
    kind: drift
    claim: "table3 no drift: STB-PHD's per-step OSPA keeps its level over the lift (slope)"
    experiment: table3
    metric: drift
    series: ospa
    unit: cm/s
    direction: equal
    sesoi: 0.1
    family: t3
    n: 10  # pilot: 10

  # Table 4: STB-PHD "achieving optimal results across all three metrics: OSPA, ATCD and
  # TC time"; "the average estimation error of the STB-PHD algorithm was only 0.19 cm,
  # substantially lower than other methods" (decided on GOSPA, which penalises a missing
  # estimate, with d-bar and track loss beside); the Starting Point "slightly
  # underperforming STB-PHD" (Figure 4).
  - id: t4_ospa
    kind: versus
    claim: "table4 OSPA: STB-PHD {word} {other}"
    experiment: table4
    metric: ospa_pct
    versus: [lmb, tpmbm, phd_ha, smc_phd]
    direction: paper
    sesoi: 1.0
    family: t4_ospa
    n: 100  # pilot: 200, capped at 100
  - id: t4_ospa_starting_point
    kind: versus
    claim: "table4 OSPA: STB-PHD {word} {other}"
    experiment: table4
    metric: ospa_pct
    versus: [starting_point]
    settings: [paper]  # physics only: the same runs in both settings
    direction: lower
    sesoi: 1.0
    family: t4_ospa
    n: 12  # pilot: 12
  - id: t4_error
    kind: versus
    claim: "table4 mean error (GOSPA): STB-PHD {word} {other}"
    experiment: table4
    metric: gospa_cm
    paper_metric: mean_error_cm
    versus: [lmb, tpmbm, phd_ha, smc_phd]
    direction: paper
    sesoi: 0.05
    family: t4_error
    n: 100  # pilot: 200, capped at 100
  - id: t4_error_starting_point
    kind: versus
    claim: "table4 mean error (GOSPA): STB-PHD {word} {other}"
    experiment: table4
    metric: gospa_cm
    versus: [starting_point]
    settings: [paper]  # physics only: the same runs in both settings
    direction: lower
    sesoi: 0.05
    family: t4_error
    n: 11  # pilot: 11
  - id: t4_atcd
    kind: versus
    claim: "table4 ATCD: STB-PHD {word} {other}"
    experiment: table4
    metric: atcd_pct
    versus: [lmb, tpmbm, phd_ha, smc_phd]
    direction: paper
    sesoi: 1.0
    family: t4_atcd
    n: 100  # pilot: 200, capped at 100
  - id: t4_tc
    kind: versus
    claim: "table4 TC Time: STB-PHD {word} {other} (the share of differing trials in which it completes later)"
    experiment: table4
    controller: posture
    metric: tc_time_s
    estimand: sign_share
    versus: [lmb, tpmbm, phd_ha, smc_phd]
    direction: paper
    sesoi: 0.25
    family: t4_tc
    n: 100  # pilot: 200, capped at 100
  - id: t4_time
    kind: versus
    claim: "table4 computation time: STB-PHD {word} {other}"
    experiment: timing_table4
    metric: comp_time_s
    versus: [lmb, tpmbm, phd_ha, smc_phd]
    direction: paper
    sesoi: 0.182  # log(1.2): a 20 % difference in run time
    family: t4_time
    # pilot: 10. Raised to the cap (2026-12-24, before any verdict changed; every one of
    # these rows was the same at 10 and at 40): STB-PHD and LMB run within ~5 % of each
    # other, and this VM moves that ratio by 0.05-0.08 (log) from one process to the next,
    # a shift no interval over trials holds; at n = 10 the rows' intervals ended within
    # 0.02 of +-sesoi and two runs of the check split on one (equivalent / undecided). At 40
    # the interval's half-width is ~0.03 instead of ~0.08 (docs/metrics.md, run times).
    n: 40
  - id: t4_sanity
    kind: versus
    claim: "sanity OSPA (not a paper claim): STB-PHD {word} {other}"
    experiment: table4
    metric: ospa_pct
    versus: [gm_phd, kf, ukf]
    settings: [fair]
    direction: lower
    sesoi: 1.0
    family: t4_sanity
    paper_claim: false
    n: 100  # pilot: 144, capped at 100

  # Table 5: "when gamma = 1 ... OSPA deteriorated"; gamma = 0 "its poorest performance";
  # "an optimal balance ... when gamma = 0.7" (the interior optimum, ONE intersection-union
  # claim); ATCD and d-bar improve with gamma (the table's trends, read from the CSV).
  - id: t5_optimum
    kind: optimum
    claim: "table5 interior optimum: OSPA at γ = {best} (the paper's γ*) lower than at {against}"
    experiment: table5
    metric: ospa_pct
    best: paper
    against: [0, 1]
    readings: [default, paper]
    direction: lower
    sesoi: 1.0
    family: t5_optimum
    n: 21  # pilot: 21
  - id: t5_atcd
    kind: trend
    claim: "table5 ATCD {word} with γ (over 0-1)"
    experiment: table5
    metric: atcd_pct
    factor: gamma
    readings: [default, paper]
    direction: paper
    sesoi: 1.0
    family: t5_trend
    n: 200  # pilot: 200
  - id: t5_error
    kind: trend
    claim: "table5 mean error (GOSPA) {word} with γ (over 0-1)"
    experiment: table5
    metric: gospa_cm
    paper_metric: mean_error_cm
    factor: gamma
    readings: [default, paper]
    direction: paper
    sesoi: 0.05
    family: t5_trend
    n: 200  # pilot: 200
  - id: t5_time
    kind: trend
    claim: "table5 computation time {word} with γ (over 0-1)"
    experiment: timing_table5
    metric: comp_time_s
    factor: gamma
    direction: paper
    sesoi: 0.182
    family: t5_time
    n: 40  # pilot: 40

  # Table 7 (Section 4.4): "the data loss rate significantly impacts the OSPA metric and the
  # mean error, while its effects on the ATCD metric, computation time, and TC Time are less
  # pronounced"; "an increase in the mass ... has a relatively minor impact on the OSPA and
  # ATCD metrics but a more significant effect on the average error and computation time";
  # "maintains stable predictions even with a data loss rate as high as 15 %" (the track
  # kept: track loss at 15 % within 0.05 of 5 %). Within-trial fits (the trials are blocks).
  - id: t7_loss_ospa
    kind: trend
    claim: "table7 OSPA {word} with the F/T loss rate (over 5-15 %)"
    experiment: table7
    metric: ospa_pct
    factor: loss
    covariates: [mass]
    direction: higher
    sesoi: 1.0
    family: t7_loss
    n: 100  # pilot: 100
  - id: t7_loss_error
    kind: trend
    claim: "table7 mean error (GOSPA) {word} with the F/T loss rate (over 5-15 %)"
    experiment: table7
    metric: gospa_cm
    factor: loss
    covariates: [mass]
    direction: higher
    sesoi: 0.05
    family: t7_loss
    n: 100  # pilot: 100
  - id: t7_loss_atcd
    kind: trend
    claim: "table7 ATCD {word} with the F/T loss rate (over 5-15 %)"
    experiment: table7
    metric: atcd_pct
    factor: loss
    covariates: [mass]
    direction: equal
    sesoi: 1.0
    family: t7_loss
    n: 100  # pilot: 100
  - id: t7_stable
    kind: trend
    claim: "table7 stable up to 15 % loss: track loss {word} with the F/T loss rate (over 5-15 %)"
    experiment: table7
    metric: track_loss
    factor: loss
    covariates: [mass]
    direction: equal
    sesoi: 0.05
    family: t7_loss
    n: 57  # pilot: 57
  - id: t7_mass_ospa
    kind: trend
    claim: "table7 OSPA {word} with the mass (over 5.25-5.74 kg)"
    experiment: table7
    metric: ospa_pct
    factor: mass
    covariates: [loss]
    direction: equal
    sesoi: 1.0
    family: t7_mass
    n: 72  # pilot: 72
  - id: t7_mass_atcd
    kind: trend
    claim: "table7 ATCD {word} with the mass (over 5.25-5.74 kg)"
    experiment: table7
    metric: atcd_pct
    factor: mass
    covariates: [loss]
    direction: equal
    sesoi: 1.0
    family: t7_mass
    n: 92  # pilot: 92
  - id: t7_mass_error
    kind: trend
    claim: "table7 mean error (GOSPA) {word} with the mass (over 5.25-5.74 kg)"
    experiment: table7
    metric: gospa_cm
    factor: mass
    covariates: [loss]
    direction: higher
    sesoi: 0.05
    family: t7_mass
    n: 72  # pilot: 72
  - id: t7_tc_loss
    kind: trend
    claim: "table7 TC Time {word} with the F/T loss rate (the share of trials completing later at 15 % than at 5 %)"
    experiment: table7
    controller: posture
    metric: tc_time_s
    estimand: sign_share
    factor: loss
    covariates: [mass]
    direction: equal
    sesoi: 0.25
    family: t7_tc
    n: 10  # pilot: 10
  - id: t7_tc_mass
    kind: trend
    claim: "table7 TC Time {word} with the mass (the share of trials completing later at 5.74 kg than at 5.25 kg)"
    experiment: table7
    controller: posture
    metric: tc_time_s
    estimand: sign_share
    factor: mass
    covariates: [loss]
    direction: equal
    sesoi: 0.25
    family: t7_tc
    n: 10  # pilot: 10
  - id: t7_time_mass
    kind: trend
    claim: "table7 computation time {word} with the mass (over 5.25-5.74 kg)"
    experiment: timing_table7
    metric: comp_time_s
    factor: mass
    covariates: [loss]
    direction: higher
    sesoi: 0.182
    family: t7_time
    n: 10  # pilot: 10
  - id: t7_time_loss
    kind: trend
    claim: "table7 computation time {word} with the F/T loss rate (over 5-15 %)"
    experiment: timing_table7
    metric: comp_time_s
    factor: loss
    covariates: [mass]
    direction: equal
    sesoi: 0.182
    family: t7_time
    n: 10  # pilot: 10

  # Where could the physics reference help? (not the paper's claims) gamma = 0.7 and 1
  # against gamma = 0 per world knob and reading (experiment=mismatch).
  - id: mm_ospa
    kind: mismatch
    claim: "mismatch OSPA: {arm} lower than γ = 0"
    experiment: mismatch
    metric: ospa_pct
    gammas: [0.7, 1]
    worlds: [ideal]
    direction: lower
    sesoi: 1.0
    family: mm_ospa
    paper_claim: false
    n: 30  # pilot: 60, capped at 30
  - id: mm_error
    kind: mismatch
    claim: "mismatch GOSPA: {arm} lower than γ = 0"
    experiment: mismatch
    metric: gospa_cm
    gammas: [0.7, 1]
    worlds: [ideal]
    direction: lower
    sesoi: 0.05
    family: mm_error
    paper_claim: false
    n: 30  # pilot: 60, capped at 30
