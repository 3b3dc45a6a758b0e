// Must NOT compile under the RT flags (-fno-rtti).
#include <typeinfo>

struct C3ProbeBase {
  virtual ~C3ProbeBase() = default;
};

const char* c3_probe_rtti(const C3ProbeBase& b) {
  return typeid(b).name();
}
