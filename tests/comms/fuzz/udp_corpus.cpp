// Writes the UDP fuzz target's seed corpus into DIR: valid datagrams with 0, 1 and 2 hands
// (from the first frames of the bundled two-hand recording), each once raw (a valid MAC
// with the fixed key) and once in "sign me" form, plus a truncated and a bad-magic one.
#include <sys/stat.h>

#include <cstdio>
#include <string>
#include <vector>

#include "c3/comms/recording.hpp"
#include "c3/comms/udp.hpp"

#include "fuzz_key.hpp"

using namespace c3::comms;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_udp_corpus DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  mkdir(dir.c_str(), 0755);
  auto rec = load_recording(std::string(C3_DATA_DIR) + "/three-claps.v6.jsonl.gz");
  if (!rec.ok()) {
    std::fprintf(stderr, "cannot load the bundled recording\n");
    return 1;
  }
  const UdpKey key = fuzz::fixed_key();
  int n = 0;
  auto write = [&](std::uint8_t mode, const std::uint8_t* p, std::size_t len) {
    const std::string path = dir + "/seed" + std::to_string(n++);
    FILE* f = std::fopen(path.c_str(), "wb");
    if (f == nullptr) {
      return false;
    }
    std::fputc(mode, f);
    std::fwrite(p, 1, len, f);
    std::fclose(f);
    return true;
  };
  for (std::size_t i = 0; i < 3; ++i) {
    const HandFrame& f = rec.value().frames[i];
    for (std::uint8_t hands = 0; hands <= 2; ++hands) {
      DatagramHeader h;
      h.hand_count = hands;
      h.sender_id = 1;
      h.sequence = 100 + i;
      h.send_time_unix_us = 1'700'000'000'000'000;
      h.source_timestamp_us = f.source_timestamp_us;
      h.source_frame_id = f.source_frame_id;
      std::array<CandidateHand, 2> hs{};
      for (std::size_t k = 0; k < 2; ++k) {
        const HandSample& s = f.hands[k];
        hs[k].type = k == 0 ? HandType::kLeft : HandType::kRight;
        hs[k].tracking_id = s.tracking_id;
        hs[k].palm_position_mm = s.palm_position_mm;
        hs[k].palm_velocity_mm_s = s.palm_velocity_mm_s;
        hs[k].palm_normal = s.palm_normal;
        hs[k].direction = s.direction;
        hs[k].grab_strength = static_cast<double>(s.grab_strength);
        hs[k].pinch_strength = static_cast<double>(s.pinch_strength);
        hs[k].confidence = static_cast<double>(s.confidence);
        hs[k].extended_fingers = s.extended_fingers;
      }
      std::array<std::uint8_t, kUdpMaxDatagramBytes> buf{};
      const std::size_t len = encode_datagram(h, hs.data(), key, buf);
      if (len == 0 || !write(fuzz::kRaw, buf.data(), len) || !write(fuzz::kSign, buf.data(), len)) {
        return 1;
      }
      if (i == 0 && hands == 2) {
        (void)write(fuzz::kRaw, buf.data(), len / 2);  // truncated
        buf[0] = 'X';
        (void)write(fuzz::kSign, buf.data(), len);  // bad magic
      }
    }
  }
  std::printf("fuzz_udp_corpus: %d seeds in %s\n", n, dir.c_str());
  return 0;
}
