// The firmware's register layer replaced by a recorder, for the tests that run the firmware's
// logic on the host (tests/hardware): every PWM write, every frame the firmware sends decoded
// and sorted by type, the EEPROM it saves and the model flash it writes. The real register
// layer runs in the firmware-in-the-loop tests (tests/fil).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "firmware/logic/firmware_core.h"

namespace valverl::testing {

struct RecordingHal : fw::Hal {
  std::vector<uint16_t> pwm_writes;
  std::vector<proto::SamplePayload> samples;
  std::vector<proto::InfoPayload> infos;
  std::vector<proto::PolicyOutPayload> outs;
  std::vector<proto::ModelAckPayload> acks;
  std::vector<uint8_t> answer_seqs;  // the frame seq of every answer
  std::vector<uint8_t> eeprom = std::vector<uint8_t>(fw::kEepromSize, 0xFF);
  std::vector<uint8_t> flash = std::vector<uint8_t>(fw::kModelCapacity, 0xFF);
  int page_writes = 0;
  bool tx_full = false;  // send() refuses, as a full UART buffer does
  proto::Decoder out;

  uint16_t set_pwm(uint16_t pwm) override {
    pwm_writes.push_back(pwm);
    return pwm;
  }
  bool send(const uint8_t* data, uint8_t n) override {
    if (tx_full) return false;
    proto::Frame f;
    for (uint8_t i = 0; i < n; ++i) {
      out.push(data[i]);
      while (out.next(f)) {
        proto::SamplePayload s;
        proto::InfoPayload info;
        proto::PolicyOutPayload o;
        proto::ModelAckPayload a;
        if (proto::is_answer(f.type)) answer_seqs.push_back(f.seq);
        if (parse_sample(f, s) == proto::kOk)
          samples.push_back(s);
        else if (parse_info(f, info) == proto::kOk)
          infos.push_back(info);
        else if (parse_policy_out(f, o) == proto::kOk)
          outs.push_back(o);
        else if (parse_model_ack(f, a) == proto::kOk)
          acks.push_back(a);
        else
          ADD_FAILURE() << "firmware sent an unparsable frame";
      }
    }
    return true;
  }
  void save(const uint8_t* ee, uint8_t n) override { eeprom.assign(ee, ee + n); }
  fw::ModelMem model() override { return {{flash.data()}}; }
  bool write_model_page(uint16_t offset, const uint8_t* page) override {
    std::copy(page, page + fw::kModelPage, flash.begin() + offset);
    ++page_writes;
    return true;
  }
};

}  // namespace valverl::testing
