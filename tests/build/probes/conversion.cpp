// Must NOT compile under the RT flags (-Wconversion -Werror): silent narrowing.
float c3_probe_conversion(double x) {
  float f = x;
  return f;
}
