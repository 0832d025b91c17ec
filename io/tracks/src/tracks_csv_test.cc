#include "i2x/tracks/tracks_csv.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>

namespace i2x::tracks {
namespace {

const std::string kTestData = std::string(I2X_SOURCE_DIR) + "/io/tracks/testdata/";

const Track* find(const TrackFrame& f, uint32_t id) {
  for (int i = 0; i < f.num_tracks; ++i) {
    if (f.tracks[static_cast<size_t>(i)].id == id) return &f.tracks[static_cast<size_t>(i)];
  }
  return nullptr;
}

TEST(TracksCsv, BadRowsAreCountedByCauseAndGoodRowsBesideThemKept) {
  TracksCsvReplay replay;
  std::string error;
  ASSERT_TRUE(replay.load(kTestData + "bad_rows.csv", &error)) << error;
  const CsvCounters& c = replay.counters();
  EXPECT_EQ(c.rows, 11u);
  EXPECT_EQ(c.non_finite, 2u);    // nan x, inf theta
  EXPECT_EQ(c.duplicate_id, 1u);  // id 1 twice at .1
  EXPECT_EQ(c.bad_rows, 2u);      // short row, id "six"
  EXPECT_EQ(c.unknown_type, 1u);  // UFO, kept

  // Frames in time order even though the file is not.
  ASSERT_EQ(replay.frame_count(), 3u);
  const TrackFrame* f0 = replay.next();
  EXPECT_NEAR(f0->timestamp_s, 1626159700.0, 1e-6);
  ASSERT_EQ(f0->num_tracks, 1);
  EXPECT_EQ(f0->tracks[0].type, AgentType::kBicycle);

  const TrackFrame* f1 = replay.next();
  ASSERT_EQ(f1->num_tracks, 2);  // ids 1 and 2; the bus with NaN x and the duplicate dropped
  const Track* car = find(*f1, 1);
  ASSERT_NE(car, nullptr);
  EXPECT_EQ(car->x, 10.0f);  // the first row of id 1, not the duplicate
  EXPECT_EQ(car->type, AgentType::kCar);
  EXPECT_FLOAT_EQ(car->v_x, 5.0f);
  EXPECT_FLOAT_EQ(car->length, 4.5f);
  EXPECT_EQ(find(*f1, 2)->type, AgentType::kPedestrian);

  const TrackFrame* f2 = replay.next();
  EXPECT_EQ(f2->num_tracks, 3);  // 1, 2, and the UFO as unknown
  EXPECT_EQ(find(*f2, 7)->type, AgentType::kUnknown);
  EXPECT_EQ(find(*f2, 4), nullptr);
  EXPECT_EQ(f2->sequence, 2u);
  EXPECT_EQ(replay.next(), nullptr);
  replay.rewind();
  const TrackFrame* again = replay.next();
  ASSERT_NE(again, nullptr);
  EXPECT_NEAR(again->timestamp_s, 1626159700.0, 1e-6);
  EXPECT_EQ(again->num_tracks, 1);
  EXPECT_EQ(again->sequence, 0u);
  // The frame's view holds exactly its tracks.
  EXPECT_EQ(replay.frame(2).tracks.size(), 3u);
  EXPECT_EQ(replay.frame(2).sequence, 2u);
}

TEST(TracksCsv, TypeNamesFollowV2xSeq) {
  EXPECT_EQ(agent_type_from_names("VEHICLE", "BUS"), AgentType::kBus);
  EXPECT_EQ(agent_type_from_names("VEHICLE", "TRUCK"), AgentType::kTruck);
  EXPECT_EQ(agent_type_from_names("VEHICLE", "VAN"), AgentType::kCar);
  EXPECT_EQ(agent_type_from_names("VEHICLE", ""), AgentType::kCar);
  EXPECT_EQ(agent_type_from_names("BICYCLE", "TRICYCLIST"), AgentType::kBicycle);
  EXPECT_EQ(agent_type_from_names("motorcyclist", ""), AgentType::kMotorcycle);
  EXPECT_EQ(agent_type_from_names("PEDESTRIAN", "PEDESTRIAN"), AgentType::kPedestrian);
  EXPECT_EQ(agent_type_from_names("", ""), AgentType::kUnknown);
}

TEST(TracksCsv, WrongHeaderOrMissingFileIsAClearError) {
  std::string error;
  TracksCsvReplay replay;
  EXPECT_FALSE(replay.load("/nonexistent.csv", &error));
  EXPECT_NE(error.find("cannot open"), std::string::npos);
  const auto path = std::filesystem::temp_directory_path() / "i2x_tracks_bad_header.csv";
  std::ofstream(path) << "track_id,frame_id,x,y\n1,0,1,2\n";
  EXPECT_FALSE(replay.load(path.string(), &error));
  EXPECT_NE(error.find("V2X-Seq"), std::string::npos);
  std::filesystem::remove(path);
}

// Real pedestrians (SinD, Changchun) written in the V2X-Seq schema and read
// back: every track at every frame, positions unchanged.
TEST(TracksCsv, ReplaysRealSindPedestriansWrittenAsV2xSeq) {
  std::ifstream in(std::string(I2X_SHARED_DATA) +
                   "/sind/Changchun/changchun_pudong_507_009/Ped_smoothed_tracks.csv");
  ASSERT_TRUE(in);
  const auto path = std::filesystem::temp_directory_path() /
                    ("i2x_sind_as_v2xseq_" + std::to_string(::getpid()) + ".csv");
  std::ofstream out(path);
  out << "city,timestamp,id,type,sub_type,tag,x,y,z,length,width,height,theta,v_x,v_y,"
         "intersect_id\n";
  std::string line;
  std::getline(in, line);
  std::map<int, int> tracks_per_frame;
  std::map<std::pair<int, int>, std::pair<double, double>> position;  // (frame, id)
  while (std::getline(in, line)) {
    std::istringstream row(line);
    std::string id, frame, ts, type, x, y, vx, vy;
    for (std::string* field : {&id, &frame, &ts, &type, &x, &y, &vx, &vy})
      std::getline(row, *field, ',');
    const int track = std::stoi(id.substr(1));  // "P12" -> 12
    const int f = std::stoi(frame);
    ++tracks_per_frame[f];
    position[{f, track}] = {std::stod(x), std::stod(y)};
    out << "changchun," << f / 10 << '.' << f % 10 << ',' << track
        << ",PEDESTRIAN,PEDESTRIAN,OTHERS," << x << ',' << y << ",0,0.5,0.5,1.7,"
        << std::atan2(std::stod(vy), std::stod(vx)) << ',' << vx << ',' << vy << ",changchun#1\n";
  }
  out.close();
  TracksCsvReplay replay;
  std::string error;
  ASSERT_TRUE(replay.load(path.string(), &error)) << error;
  std::filesystem::remove(path);
  EXPECT_EQ(replay.counters().bad_rows + replay.counters().non_finite +
                replay.counters().duplicate_id + replay.counters().unknown_type,
            0u);
  ASSERT_EQ(replay.frame_count(), tracks_per_frame.size());
  size_t checked = 0;
  for (size_t i = 0; i < replay.frame_count(); ++i) {
    const CsvFrameView f = replay.frame(i);
    const int frame = static_cast<int>(std::lround(f.timestamp_s * 10));
    ASSERT_EQ(f.tracks.size(), static_cast<size_t>(tracks_per_frame.at(frame)))
        << "frame " << frame;
    for (const Track& track : f.tracks) {
      const auto [x, y] = position.at({frame, static_cast<int>(track.id)});
      EXPECT_NEAR(track.x, x, 1e-3);
      EXPECT_NEAR(track.y, y, 1e-3);
      EXPECT_EQ(track.type, AgentType::kPedestrian);
      ++checked;
    }
  }
  EXPECT_EQ(checked, position.size());
}

std::string write_csv(const std::string& name, const std::string& rows) {
  const auto path = std::filesystem::temp_directory_path() / name;
  std::ofstream(path) << "city,timestamp,id,type,sub_type,tag,x,y,z,length,width,height,theta,"
                         "v_x,v_y,intersect_id\n"
                      << rows;
  return path.string();
}

std::string row(const std::string& time, int id) {
  return "SUMO," + time + "," + std::to_string(id) +
         ",VEHICLE,CAR,OTHERS,1.0,2.0,0.0,4.6,1.85,1.5,0.1,5.0,0.0,x\n";
}

// Issue 18: timestamp 1e10 overflowed the cycle's int64 nanoseconds (UBSan in
// signal_tracker.cc; in release that cycle's fragments decoded as out_of_range).
TEST(TracksCsv, TimestampsOutsideTheRangeAreCountedAndDropped) {
  const std::string path =
      write_csv("i2x_tracks_bad_time.csv", row("1700018000.0", 1) + row("1e10", 2) + row("-5", 3) +
                                               row("4102444801", 4) + row("1700018000.1", 5));
  TracksCsvReplay replay;
  std::string error;
  ASSERT_TRUE(replay.load(path, &error)) << error;
  EXPECT_EQ(replay.counters().bad_timestamp, 3u);
  ASSERT_EQ(replay.frame_count(), 2u);  // the two good rows, nothing else
  EXPECT_NEAR(replay.frame(1).timestamp_s, 1700018000.1, 1e-6);
  std::filesystem::remove(path);
}

// Issue 18: 600 agents at one time, 88 beyond the frame's capacity: counted.
TEST(TracksCsv, RowsBeyondTheFrameCapacityAreCounted) {
  std::string rows;
  for (int id = 1; id <= kMaxTracksPerFrame + 88; ++id) rows += row("1700018000.0", id);
  const std::string path = write_csv("i2x_tracks_too_many.csv", rows);
  TracksCsvReplay replay;
  std::string error;
  ASSERT_TRUE(replay.load(path, &error)) << error;
  EXPECT_EQ(replay.counters().too_many, 88u);
  ASSERT_EQ(replay.frame_count(), 1u);
  EXPECT_EQ(replay.frame(0).tracks.size(), static_cast<size_t>(kMaxTracksPerFrame));
  std::filesystem::remove(path);
}

}  // namespace
// The recording is stored compactly; a copied frame is the full TrackFrame a
// cycle reads, with nothing of the larger frame copied before it left over.
TEST(TracksCsv, CopiedFramesHoldExactlyTheirTracks) {
  std::string rows;
  for (int id = 1; id <= 5; ++id) rows += row("1700018000.0", id);
  rows += row("1700018000.1", 9) + row("1700018000.1", 9);  // a duplicate at .1
  const std::string path = write_csv("i2x_tracks_copy.csv", rows);
  TracksCsvReplay replay;
  std::string error;
  ASSERT_TRUE(replay.load(path, &error)) << error;
  std::filesystem::remove(path);
  ASSERT_EQ(replay.frame_count(), 2u);
  EXPECT_EQ(replay.counters().duplicate_id, 1u);
  auto frame = std::make_unique<TrackFrame>();
  replay.copy_frame(0, frame.get());
  EXPECT_EQ(frame->num_tracks, 5);
  EXPECT_EQ(frame->tracks[4].id, 5u);
  replay.copy_frame(1, frame.get());
  EXPECT_NEAR(frame->timestamp_s, 1700018000.1, 1e-6);
  EXPECT_EQ(frame->sequence, 1u);
  ASSERT_EQ(frame->num_tracks, 1);
  EXPECT_EQ(frame->tracks[0].id, 9u);
  for (size_t t = 1; t < 5; ++t) EXPECT_EQ(frame->tracks[t].id, 0u) << t;
}

}  // namespace i2x::tracks
