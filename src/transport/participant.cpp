#include "coharvest/transport/participant.hpp"

#include <charconv>
#include <cstdlib>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <set>
#include <stdexcept>

#include "coharvest/core/errors.hpp"
#include "coharvest/core/resource_paths.hpp"

namespace coharvest::transport {

namespace dds = eprosima::fastdds::dds;

namespace {

using eprosima::fastrtps::types::ReturnCode_t;

std::string writerProfileName(QosClass qos) { return "coharvest_" + std::string(qosClassName(qos)) + "_writer"; }
std::string readerProfileName(QosClass qos) { return "coharvest_" + std::string(qosClassName(qos)) + "_reader"; }

std::filesystem::path canonicalOrSame(const std::filesystem::path& path) {
  std::error_code error;
  const std::filesystem::path canonical = std::filesystem::weakly_canonical(path, error);
  return error ? path : canonical;
}

// Fast DDS keeps XML profiles in one process-wide manager: loading a file twice, or two files
// that both define coharvest_participant, fails. Remember what this process loaded.
struct LoadedProfiles {
  std::mutex mutex;
  std::set<std::filesystem::path> files;
  std::filesystem::path participant_file;
};

LoadedProfiles& loadedProfiles() {
  static LoadedProfiles loaded;
  return loaded;
}

std::filesystem::path defaultQosFile() { return core::findDataFile(kQosProfile); }

}  // namespace

std::filesystem::path resolveProfileFile(std::string_view flag_value, std::string_view env_value) {
  if (!flag_value.empty()) {
    const std::filesystem::path path(flag_value);
    if (!std::filesystem::is_regular_file(path)) {
      throw core::InputError("--dds-profile: DDS profile file '" + path.string() +
                             "' does not exist; pass an XML file such as " + kLocalhostProfile);
    }
    return path;
  }
  if (!env_value.empty()) {
    const std::filesystem::path path(env_value);
    if (!std::filesystem::is_regular_file(path)) {
      throw core::InputError(std::string(kDdsProfileEnv) + ": DDS profile file '" + path.string() +
                             "' does not exist; set it to an XML file such as " + kLocalhostProfile +
                             " or unset it for the localhost default");
    }
    return path;
  }
  return core::findDataFile(kLocalhostProfile);
}

std::filesystem::path resolveProfileFileFromEnvironment(std::string_view flag_value) {
  const char* env = std::getenv(kDdsProfileEnv);
  return resolveProfileFile(flag_value, env == nullptr ? std::string_view() : std::string_view(env));
}

int parseParticipantIdOverride(std::string_view env_value) {
  if (env_value.empty()) return -1;
  int id = -1;
  const auto [end, error] = std::from_chars(env_value.data(), env_value.data() + env_value.size(), id);
  if (error != std::errc() || end != env_value.data() + env_value.size() || id < 0 || id > kMaxParticipantId) {
    throw core::InputError(std::string(kDdsParticipantIdEnv) + "='" + std::string(env_value) +
                           "': expected an RTPS participant id in [0, " + std::to_string(kMaxParticipantId) +
                           "]; unset it to let Fast DDS choose");
  }
  return id;
}

namespace detail {

void loadXmlProfilesOnce(const std::filesystem::path& file) {
  LoadedProfiles& loaded = loadedProfiles();
  const std::filesystem::path key = canonicalOrSame(file);
  std::lock_guard<std::mutex> lock(loaded.mutex);
  if (loaded.files.count(key) != 0) {
    return;
  }
  if (!std::filesystem::is_regular_file(file)) {
    throw core::InputError("DDS profile file '" + file.string() + "' does not exist");
  }
  if (dds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(file.string()) != ReturnCode_t::RETCODE_OK) {
    throw core::InputError("DDS profile file '" + file.string() +
                           "' was refused by Fast DDS (its XMLPARSER error above names the element); "
                           "fix the XML or pass another file with --dds-profile");
  }
  loaded.files.insert(key);
}

eprosima::fastrtps::PublisherAttributes writerAttributes(QosClass qos) {
  loadXmlProfilesOnce(defaultQosFile());
  eprosima::fastrtps::PublisherAttributes attributes;
  if (eprosima::fastrtps::xmlparser::XMLProfileManager::fillPublisherAttributes(writerProfileName(qos), attributes,
                                                                                  false) !=
      eprosima::fastrtps::xmlparser::XMLP_ret::XML_OK) {
    throw core::InputError("DDS QoS file has no <data_writer profile_name=\"" + writerProfileName(qos) + "\">");
  }
  return attributes;
}

eprosima::fastrtps::SubscriberAttributes readerAttributes(QosClass qos) {
  loadXmlProfilesOnce(defaultQosFile());
  eprosima::fastrtps::SubscriberAttributes attributes;
  if (eprosima::fastrtps::xmlparser::XMLProfileManager::fillSubscriberAttributes(readerProfileName(qos), attributes,
                                                                                   false) !=
      eprosima::fastrtps::xmlparser::XMLP_ret::XML_OK) {
    throw core::InputError("DDS QoS file has no <data_reader profile_name=\"" + readerProfileName(qos) + "\">");
  }
  return attributes;
}

ParticipantCore::ParticipantCore(const ParticipantOptions& options) {
  if (options.domain_id < 0 || options.domain_id > kMaxDomainId) {
    throw std::invalid_argument("DDS domain id " + std::to_string(options.domain_id) + " is outside [0, " +
                                std::to_string(kMaxDomainId) + "]");
  }
  domain_id = options.domain_id;
  profile_file = options.profile_file.empty() ? resolveProfileFileFromEnvironment("") : options.profile_file;
  const std::filesystem::path qos_file = options.qos_file.empty() ? defaultQosFile() : options.qos_file;

  LoadedProfiles& loaded = loadedProfiles();
  {
    std::lock_guard<std::mutex> lock(loaded.mutex);
    const std::filesystem::path key = canonicalOrSame(profile_file);
    if (!loaded.participant_file.empty() && loaded.participant_file != key) {
      throw core::InputError("DDS profile file '" + profile_file.string() + "': this process already uses '" +
                             loaded.participant_file.string() +
                             "'; Fast DDS keeps profiles process-wide, so use one profile file per process");
    }
    loaded.participant_file = key;
  }
  loadXmlProfilesOnce(qos_file);
  loadXmlProfilesOnce(profile_file);

  auto* factory = dds::DomainParticipantFactory::get_instance();
  dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(kParticipantProfileName, qos) != ReturnCode_t::RETCODE_OK) {
    throw core::InputError("DDS profile file '" + profile_file.string() + "' has no <participant profile_name=\"" +
                           kParticipantProfileName + "\">; every coharvest profile file must define one");
  }
  qos.name(options.name);
  int participant_id = options.participant_id;
  if (participant_id < 0) {
    const char* env = std::getenv(kDdsParticipantIdEnv);
    participant_id = parseParticipantIdOverride(env == nullptr ? std::string_view() : std::string_view(env));
  } else if (participant_id > kMaxParticipantId) {
    throw std::invalid_argument("DDS participant id " + std::to_string(participant_id) + " is outside [0, " +
                                std::to_string(kMaxParticipantId) + "]");
  }
  // Fast DDS 2.9 names a participant's shared-memory port after its unicast port, i.e. after its
  // id. A process that reuses the id of one killed with -9 finds that port a zombie and replaces
  // its segment, while the peers keep writing into the old one they have mapped
  // (eProsima/Fast-DDS#4728, fixed after 2.9): the newcomer then hears nothing. A fresh id
  // gives it a fresh port.
  if (participant_id >= 0) qos.wire_protocol().participant_id = participant_id;
  participant = factory->create_participant(domain_id, qos, options.listener);
  if (participant == nullptr) {
    throw std::runtime_error("Fast DDS could not create a participant on domain " + std::to_string(domain_id) +
                             " with profile '" + profile_file.string() +
                             "' (see its log above; after a crash, 'fastdds shm clean' removes stale segments)");
  }
  publisher = participant->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  subscriber = participant->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (publisher == nullptr || subscriber == nullptr) {
    factory->delete_participant(participant);
    throw std::runtime_error("Fast DDS could not create the publisher/subscriber of the participant");
  }
}

ParticipantCore::~ParticipantCore() {
  participant->delete_contained_entities();
  dds::DomainParticipantFactory::get_instance()->delete_participant(participant);
}

void ParticipantCore::registerType(const std::string& dds_type_name,
                                   const std::function<dds::TopicDataType*()>& make_type) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (participant->find_type(dds_type_name).empty()) {
    dds::TypeSupport type(make_type());
    if (type.register_type(participant) != ReturnCode_t::RETCODE_OK) {
      throw std::runtime_error("Fast DDS refused to register type '" + dds_type_name + "'");
    }
  }
}

dds::Topic* ParticipantCore::topic(const std::string& topic_name, const std::string& dds_type_name) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto known = topics_.find(topic_name);
  if (known != topics_.end()) {
    if (topic_types_.at(topic_name) != dds_type_name) {
      throw std::invalid_argument("topic '" + topic_name + "' already carries '" + topic_types_.at(topic_name) +
                                  "', not '" + dds_type_name + "'");
    }
    return known->second;
  }
  dds::Topic* created = participant->create_topic(topic_name, dds_type_name, dds::TOPIC_QOS_DEFAULT);
  if (created == nullptr) {
    throw std::runtime_error("Fast DDS could not create topic '" + topic_name + "' of type '" + dds_type_name + "'");
  }
  topics_.emplace(topic_name, created);
  topic_types_.emplace(topic_name, dds_type_name);
  return created;
}

dds::DataWriter* ParticipantCore::createWriter(const std::string& topic_name, const std::string& dds_type_name,
                                               QosClass qos, dds::DataWriterListener* listener) {
  dds::Topic* t = topic(topic_name, dds_type_name);
  dds::DataWriter* writer =
      publisher->create_datawriter_with_profile(t, writerProfileName(qos), listener, dds::StatusMask::all());
  if (writer == nullptr) {
    throw std::runtime_error("Fast DDS could not create a writer on '" + topic_name + "' with QoS profile '" +
                             writerProfileName(qos) + "'");
  }
  return writer;
}

dds::DataReader* ParticipantCore::createReader(const std::string& topic_name, const std::string& dds_type_name,
                                               QosClass qos, dds::DataReaderListener* listener) {
  dds::Topic* t = topic(topic_name, dds_type_name);
  dds::DataReader* reader =
      subscriber->create_datareader_with_profile(t, readerProfileName(qos), listener, dds::StatusMask::all());
  if (reader == nullptr) {
    throw std::runtime_error("Fast DDS could not create a reader on '" + topic_name + "' with QoS profile '" +
                             readerProfileName(qos) + "'");
  }
  return reader;
}

void ParticipantCore::deleteWriter(dds::DataWriter* writer) {
  if (writer != nullptr) {
    publisher->delete_datawriter(writer);
  }
}

void ParticipantCore::deleteReader(dds::DataReader* reader) {
  if (reader != nullptr) {
    reader->set_listener(nullptr);
    subscriber->delete_datareader(reader);
  }
}

}  // namespace detail

Participant::Participant(const ParticipantOptions& options)
    : core_(std::make_shared<detail::ParticipantCore>(options)) {}

const std::filesystem::path& Participant::profileFile() const { return core_->profile_file; }
int Participant::domainId() const { return core_->domain_id; }
dds::DomainParticipant& Participant::dds() { return *core_->participant; }

}  // namespace coharvest::transport
