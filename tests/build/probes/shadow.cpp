// Must NOT compile under the RT flags (-Wshadow -Werror).
int c3_probe_shadow(int x) {
  int y = x;
  {
    int x = y + 1;
    y = x;
  }
  return y;
}
