// The SocketCAN ports as programs of their own (feedrig-can-fw, feedrig-can-plant).
extern "C" int FEEDRIG_CAN_MAIN(int argc, char** argv);
int main(int argc, char** argv) { return FEEDRIG_CAN_MAIN(argc, argv); }
