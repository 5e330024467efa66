root:$6$saltsalt$hashhashhashhashhash:19000:0:99999:7:::
bin:*:19000:0:99999:7:::
