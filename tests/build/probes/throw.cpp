// Must NOT compile under the RT flags (-fno-exceptions).
int c3_probe_throw(int x) {
  if (x < 0) {
    throw x;
  }
  return x;
}
