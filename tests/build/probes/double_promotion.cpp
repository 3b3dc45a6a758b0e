// Must NOT compile under the RT flags (-Wdouble-promotion -Werror): a float silently
// computed in double precision.
double c3_probe_double_promotion(float f) {
  return f * 2.0;
}
