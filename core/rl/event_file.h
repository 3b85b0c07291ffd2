// TensorBoard event files: the scalars of a training's records, so
// `tensorboard --logdir DIR` plots them. The trainer writes one file per
// process into its out_dir (core/rl/trainer.h); a run's candidates then show
// up as runs named iter_II/cand_CC/train.
//
// Format (TensorFlow's TFRecord framing of tensorboard's Event protos, the
// subset in core/rl/tb_event.proto): each record is
//   uint64 length, uint32 masked_crc32c(length bytes), data[length],
//   uint32 masked_crc32c(data)
// all little-endian; the first event of a file carries file_version
// "brain.Event:2". Protobuf stays inside event_file.cc.
//
// Threading: an EventFileWriter belongs to one thread.
#ifndef ARO_CORE_RL_EVENT_FILE_H_
#define ARO_CORE_RL_EVENT_FILE_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "core/common/result.h"
#include "core/protocol/training_records.h"

namespace aro {

inline constexpr char kEventFilePrefix[] = "events.out.tfevents.";

// CRC-32C (Castagnoli, reflected 0x82F63B78), continuing from `crc`
uint32_t Crc32c(const void* data, size_t size, uint32_t crc = 0);
// TFRecord's masking: rotate right by 15, add 0xa282ead8
uint32_t MaskCrc32c(uint32_t crc);

// One TFRecord: length, masked CRC of the length, data, masked CRC of data
std::string FrameRecord(const std::string& data);

// The TensorBoard scalars of a record, tag and value; non-finite values are
// left out (JSON writes them as null)
//   episode: rollout/return, rollout/length, reward/<term> (episode sums)
//   log:     train/critic_loss, train/actor_loss, train/ent_coef,
//            train/ent_coef_loss, train/entropy, rollout/recent_return,
//            time/env_steps_per_s, time/updates_per_s, time/update_ms
//   eval:    eval/mean_return, eval/std_return, eval/mean_length,
//            eval/task_score, eval_reward/<term> (mean episode sums)
NamedValues RecordScalars(const TrainingRecord& record);

class EventFileWriter {
 public:
  // Creates DIR/events.out.tfevents.<unix seconds>.<host> (".1", ".2", ...
  // appended when the name is taken: a file is never reopened) and writes
  // its file_version event. `dir` must exist.
  static Result<std::unique_ptr<EventFileWriter>> Create(const std::string& dir);
  ~EventFileWriter();
  EventFileWriter(const EventFileWriter&) = delete;
  EventFileWriter& operator=(const EventFileWriter&) = delete;

  // one event at `step` holding a scalar per value
  Status WriteScalars(int64_t step, const NamedValues& values);
  // SessionLog START at `step`: TensorBoard drops what earlier files logged
  // at steps >= step (the steps a resumed training runs again)
  Status WriteRestart(int64_t step);
  // records of a training, as RecordScalars gives them
  Status Write(const TrainingRecord& record) {
    return WriteScalars(RecordStep(record), RecordScalars(record));
  }

  const std::string& path() const { return path_; }

 private:
  EventFileWriter(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  Status Append(const std::string& event);
  int fd_;
  std::string path_;
};

}  // namespace aro

#endif  // ARO_CORE_RL_EVENT_FILE_H_
