#pragma once

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastrtps/attributes/PublisherAttributes.h>
#include <fastrtps/attributes/SubscriberAttributes.h>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

#include "coharvest/transport/message_traits.hpp"
#include "coharvest/transport/topics.hpp"

namespace coharvest::transport {

/// Environment variable that overrides the default DDS profile file (the --dds-profile flag
/// overrides both).
inline constexpr const char* kDdsProfileEnv = "COHARVEST_DDS_PROFILE";
/// Environment variable that fixes the RTPS participant id (default: Fast DDS takes the lowest
/// free one). coharvest_launch sets it for a restarted child so that the child does not reuse
/// the id, and so the shared-memory port, of the process it replaces (see
/// parseParticipantIdOverride).
inline constexpr const char* kDdsParticipantIdEnv = "COHARVEST_DDS_PARTICIPANT_ID";
/// Highest participant id whose RTPS ports stay inside their domain's 250 ports
/// (unicast port = 7400 + 250 * domain + 11 + 2 * id).
inline constexpr int kMaxParticipantId = 119;
/// Name of the participant profile every profile file must define.
inline constexpr const char* kParticipantProfileName = "coharvest_participant";
/// Shipped profiles, relative to the data directory (see core::findDataFile).
inline constexpr const char* kLocalhostProfile = "third_party_configs/fastdds/localhost.xml";
inline constexpr const char* kFieldProfile = "third_party_configs/fastdds/field.xml";
inline constexpr const char* kDiscoveryServerProfile = "third_party_configs/fastdds/discovery_server.xml";
inline constexpr const char* kQosProfile = "third_party_configs/fastdds/qos.xml";
/// Highest domain id whose RTPS ports stay below 65535 (port = 7400 + 250 * domain + offset).
inline constexpr int kMaxDomainId = 232;

/// Which profile file a process uses: `flag_value` (--dds-profile) if given, else
/// `env_value` ($COHARVEST_DDS_PROFILE) if non-empty, else the shipped localhost profile.
/// Throws core::InputError naming the source (flag or variable) when the file does not exist.
[[nodiscard]] std::filesystem::path resolveProfileFile(std::string_view flag_value, std::string_view env_value);

/// resolveProfileFile with the value of $COHARVEST_DDS_PROFILE.
[[nodiscard]] std::filesystem::path resolveProfileFileFromEnvironment(std::string_view flag_value);

/// The participant id `env_value` ($COHARVEST_DDS_PARTICIPANT_ID) asks for, or -1 (automatic)
/// when it is empty. Throws core::InputError naming the variable for anything but an integer in
/// [0, kMaxParticipantId].
[[nodiscard]] int parseParticipantIdOverride(std::string_view env_value);

struct ParticipantOptions {
  std::filesystem::path profile_file;  ///< transports + discovery; empty: resolveProfileFileFromEnvironment("")
  std::filesystem::path qos_file;      ///< endpoint QoS profiles; empty: the shipped qos.xml
  int domain_id = 0;                   ///< [0, kMaxDomainId]
  std::string name = "coharvest";      ///< participant name shown by discovery tools
  /// [0, kMaxParticipantId], or -1: $COHARVEST_DDS_PARTICIPANT_ID if set, else automatic.
  int participant_id = -1;
  /// Discovery callbacks (topic tools); called on Fast DDS threads, must outlive the participant.
  eprosima::fastdds::dds::DomainParticipantListener* listener = nullptr;
};

namespace detail {
class ParticipantCore;
}

/// The one DDS DomainParticipant of a process, created from an XML profile file. Publishers and
/// subscribers keep it alive, so it may be destroyed before them. Fast DDS keeps XML profiles
/// process-wide, so every Participant of a process must use the same profile file.
class Participant {
 public:
  /// Throws core::InputError when a profile file is missing, malformed or lacks a profile,
  /// std::invalid_argument for a domain id outside [0, kMaxDomainId], std::runtime_error
  /// when Fast DDS cannot create the participant.
  explicit Participant(const ParticipantOptions& options);

  [[nodiscard]] const std::filesystem::path& profileFile() const;
  [[nodiscard]] int domainId() const;
  [[nodiscard]] eprosima::fastdds::dds::DomainParticipant& dds();
  [[nodiscard]] const std::shared_ptr<detail::ParticipantCore>& core() const { return core_; }

 private:
  std::shared_ptr<detail::ParticipantCore> core_;
};

namespace detail {

/// What Publisher<T>/Subscriber<T> need from the participant, kept out of the templates.
class ParticipantCore {
 public:
  ParticipantCore(const ParticipantOptions& options);
  ~ParticipantCore();
  ParticipantCore(const ParticipantCore&) = delete;
  ParticipantCore& operator=(const ParticipantCore&) = delete;

  /// Registers the type once under `dds_type_name` (make_type is called only the first time).
  void registerType(const std::string& dds_type_name,
                    const std::function<eprosima::fastdds::dds::TopicDataType*()>& make_type);
  /// Creates (or reuses) the topic; throws std::invalid_argument when the topic exists with
  /// another type.
  eprosima::fastdds::dds::Topic* topic(const std::string& topic_name, const std::string& dds_type_name);
  eprosima::fastdds::dds::DataWriter* createWriter(const std::string& topic_name, const std::string& dds_type_name,
                                                   QosClass qos, eprosima::fastdds::dds::DataWriterListener* listener);
  eprosima::fastdds::dds::DataReader* createReader(const std::string& topic_name, const std::string& dds_type_name,
                                                   QosClass qos, eprosima::fastdds::dds::DataReaderListener* listener);
  void deleteWriter(eprosima::fastdds::dds::DataWriter* writer);
  void deleteReader(eprosima::fastdds::dds::DataReader* reader);

  std::filesystem::path profile_file;
  int domain_id = 0;
  eprosima::fastdds::dds::DomainParticipant* participant = nullptr;
  eprosima::fastdds::dds::Publisher* publisher = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber = nullptr;

 private:
  std::mutex mutex_;
  std::map<std::string, std::string> topic_types_;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
};

/// Loads the shipped QoS file if needed and returns the writer/reader profile of a class as
/// Fast DDS parsed it (lets tests check the shipped QoS without creating a participant).
[[nodiscard]] eprosima::fastrtps::PublisherAttributes writerAttributes(QosClass qos);
[[nodiscard]] eprosima::fastrtps::SubscriberAttributes readerAttributes(QosClass qos);

/// Loads an XML profile file into Fast DDS once per process; throws core::InputError naming
/// the file when Fast DDS refuses it.
void loadXmlProfilesOnce(const std::filesystem::path& file);

}  // namespace detail

}  // namespace coharvest::transport
