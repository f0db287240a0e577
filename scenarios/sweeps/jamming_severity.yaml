# How much barometer noise during the jamming window (Fig. 5) each altitude estimator can take:
# the noise factor of the jammer's baro event (interference[1]) from none to 8x, EKF vs complementary
# filter closing the loop, three seeds each. The report plots altitude and estimate errors against it.
name: jamming_severity
description: Fig. 5 jamming with 1-8x barometer noise, EKF vs complementary, ADRC attitude.
scenarios: [../paper_fig5_jamming_hold.yaml]
controllers: [adrc]
estimators: [ekf, complementary]
seeds: 3
grid:
  interference[1].factor: [1.0, 2.0, 4.0, 8.0]
